"""The PID family: P, PI, PD and PID per joint, in the parallel (positional) form and in
the discrete velocity form of the SCORBOT paper with back-calculation anti-windup.

Sources:

* Lecture (``lecture-robot-control.txt``, "P, PI, PD, PID"): ``tau = Kp e + Ki int e dt +
  Kd e'``, with the derivative at sample n taken as ``Kd (e(n) - e(n-1)) / dt``.
* SCORBOT paper (``paper-scorbot-four-controllers.txt``), section 3.4, Eq. (11), the
  discrete velocity form::

      u(k) = u(k-1) + Kp [(1 + T/Ti + Td/T) e(k) - (1 + 2 Td/T) e(k-1) + Td/T e(k-2)]
             + KT T e_s(k)

  with ``e_s`` "the discrepancy between clipped and raw controller signals", Table 5
  (Kp 140/110/80, Ti 0.17/0.2/0.2 s, Td 0.22/0.182/0.2 s, KT 2.018/1.401/2.062 1/s).

Discretization (both forms, sample period ``T = Ts``):

* P: ``Kp e(k)`` (or on the measurement, see ``derivative``: only D moves).
* I: backward rectangle, ``I(k) = I(k-1) + Ki T e(k)`` (the current error counts, as in
  simple-pid and in the ``T/Ti e(k)`` term of Eq. (11)).
* D: backward difference of ``x = e`` (``derivative="error"``) or ``x = -q``
  (``derivative="measurement"``, no kick on reference steps), through the optional
  first-order filter ``Kd s / (Tf s + 1)`` discretized by backward Euler::

      D(k) = a D(k-1) + Kd (1 - a) (x(k) - x(k-1)) / T,   a = Tf / (Tf + T)

  ``Tf = 0`` is the plain difference (Eq. (11), the lecture); ``Tf = Td / N`` is the
  textbook choice with N = 2..20. With ``derivative_source="measured"`` the difference is
  replaced by the sensors' velocity (``r.qd - y.qd`` or ``-y.qd``).
* Anti-windup by back-calculation, how Eq. (11) is read here: the output before the
  correction, ``u_pre(k)``, is clipped to ``[u_min, u_max]``; ``e_s(k) = sat(u_pre) - u_pre``
  (zero while unsaturated, negative above the upper limit) and ``KT T e_s(k)`` is added to
  the integral (positional form) or to the accumulated output (velocity form). The command
  sent is ``sat(u(k))``. ``KT = 0`` is a PID without anti-windup, whose integral (or
  accumulated output) winds up while saturated.
* Start: the controller behaves as if the error had been ``e(0)`` before ``t = 0`` with a
  zero integral, so there is no derivative kick at the first sample; the velocity form
  starts from ``u(-1) = Kp e(0)``, which makes the two forms agree sample for sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..errors import ValidationError
from .base import Controller, Measurement, Reference, SimContext, check_period, gain_vector

__all__ = ["PID", "PIDState", "per_joint", "choice", "output_limits", "check_model", "njit"]

# compiled per-sample kernels; everything also runs (slower) as plain Python
from ..jit import HAVE_NUMBA, njit  # noqa: F401 - re-exported for the other controllers

# --------------------------------------------------------------------------- shared helpers
# (used by the other controller modules of this package)


def choice(field: str, value: Any, allowed: tuple[str, ...]) -> str:
    """``value`` if it is one of ``allowed``, else ValidationError naming ``field``."""
    if value not in allowed:
        raise ValidationError(
            field, f"must be one of {', '.join(map(repr, allowed))}, got {value!r}"
        )
    return value


def per_joint(arr: np.ndarray, n: int, field: str) -> np.ndarray:
    """A validated gain vector (from :func:`gain_vector`) broadcast to ``n`` joints."""
    if arr.size == n:
        return arr
    if arr.size == 1:
        out = np.full(n, float(arr[0]))
        out.setflags(write=False)
        return out
    raise ValidationError(field, f"must have {n} entries (one per joint), got {arr.size}")


def check_model(model: Any, field: str = "model") -> Any:
    from ..robot import Robot

    if not isinstance(model, Robot):
        raise ValidationError(
            field, f"must be an armbench Robot (the controller's model), got {type(model)!r}"
        )
    return model


def check_n(ctx: SimContext, n: int, who: str) -> None:
    if ctx.n != n:
        raise ValidationError("model", f"{who} has {n} joints, the simulated robot has {ctx.n}")


def _bound(value: Any, field: str) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or np.any(np.isnan(arr)):
        raise ValidationError(field, f"must be a number or a 1-D list of numbers, got {value!r}")
    arr.setflags(write=False)
    return arr


def output_limits(
    u_min: Any, u_max: Any, model: Any, output: str
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Validated command limits. Missing ones come from the model when one is given:
    ``+-V_max`` of each motor for voltage output; for torque output the actuator's
    ``N Kt I_max`` where the joint has a motor, else the link's ``tau_max``."""
    lo, hi = _bound(u_min, "u_min"), _bound(u_max, "u_max")
    if model is not None and (lo is None or hi is None):
        if output == "voltage":
            if not model.has_motors:
                raise ValidationError(
                    "model", f"voltage output needs a motor on every joint of {model.name}"
                )
            lim = np.array([a.motor.V_max for a in model.actuators])
        else:
            lim = np.array(
                [lk.tau_max if lk.actuator is None else lk.actuator.tau_max for lk in model.links]
            )
        lim.setflags(write=False)
        lo = -lim if lo is None else lo
        hi = lim if hi is None else hi
    if lo is not None and hi is not None:
        if not (lo.size == hi.size or lo.size == 1 or hi.size == 1):
            raise ValidationError("u_max", f"u_min has {lo.size} entries, u_max {hi.size}")
        if np.any(np.broadcast_to(lo, np.broadcast_shapes(lo.shape, hi.shape)) >= hi):
            raise ValidationError(
                "u_max", f"must be > u_min everywhere, got u_min {lo.tolist()}, u_max {hi.tolist()}"
            )
    if lo is None and hi is not None:
        lo = np.full(hi.shape, -np.inf)
    if hi is None and lo is not None:
        hi = np.full(lo.shape, np.inf)
    return lo, hi


def output_kind(value: Any) -> str:
    return choice("output_kind", value, ("torque", "voltage"))


# --------------------------------------------------------------------------- PID

# rows of the per-run parameter table P (10, n) and state table S (6, n)
_KP, _KIT, _KDB, _A, _KTT, _LO, _HI, _Q0, _Q1, _Q2 = range(10)
_I, _D, _XP, _E1, _E2, _U = range(6)


@njit
def _pid_step(rq, rqd, q, qd, P, S, velocity, on_error, measured, literal, filtered, limited,
              first, Ts):  # fmt: skip
    """One PID sample for every joint (module doc); updates S in place, returns (u, sat)."""
    n = q.size
    out = np.empty(n)
    sat = False
    inv_T = 1.0 / Ts
    for j in range(n):
        e = rq[j] - q[j]
        if measured:
            dx_T = (rqd[j] - qd[j]) if on_error else -qd[j]
        else:
            x = e if on_error else -q[j]
            if first:
                S[_XP, j] = x
            dx_T = (x - S[_XP, j]) * inv_T  # backward difference
            S[_XP, j] = x
        if first:
            S[_E1, j] = e
            S[_E2, j] = e
            S[_U, j] = P[_KP, j] * e
        lo, hi = P[_LO, j], P[_HI, j]
        if not velocity:
            D = P[_KDB, j] * dx_T
            if filtered:
                D += P[_A, j] * S[_D, j]
            p_term = P[_KP, j] * e
            integral = S[_I, j] + P[_KIT, j] * e
            u = p_term + integral + D
            if limited:
                es = min(max(u, lo), hi) - u  # e_s = sat(u) - u
                if es != 0.0:
                    sat = True
                    integral += P[_KTT, j] * es
                    u = min(max(p_term + integral + D, lo), hi)
            S[_I, j] = integral
            S[_D, j] = D
        else:
            if literal:  # Eq. (11) as printed
                du = P[_Q0, j] * e + P[_Q1, j] * S[_E1, j] + P[_Q2, j] * S[_E2, j]
            else:
                D = P[_KDB, j] * dx_T
                if filtered:
                    D += P[_A, j] * S[_D, j]
                du = P[_KP, j] * (e - S[_E1, j]) + P[_KIT, j] * e + (D - S[_D, j])
                S[_D, j] = D
            u = S[_U, j] + du
            if limited:
                es = min(max(u, lo), hi) - u
                if es != 0.0:
                    sat = True
                    u += P[_KTT, j] * es
                S[_U, j] = u
                u = min(max(u, lo), hi)
            else:
                S[_U, j] = u
            S[_E2, j] = S[_E1, j]
            S[_E1, j] = e
        out[j] = u
    return out, sat


class PIDState:
    """Run state of :class:`PID`: the per-joint parameter table ``P`` and the state table
    ``S`` (integral, filtered derivative, previous signal, e(k-1), e(k-2), raw output)."""

    __slots__ = ("first", "P", "S", "sat_samples")

    def __init__(self, P: np.ndarray, n: int):
        self.first = True
        self.P = P
        self.S = np.zeros((6, n))
        self.sat_samples = 0


@dataclass(frozen=True)
class PID(Controller):
    """Per-joint PID, ``u = Kp e + Ki int e + Kd e'`` (parallel gains; see the module doc).

    Kp > 0, Ki >= 0, Kd >= 0: scalars or one per joint (units: output per rad, per rad s,
    per rad/s). form: "parallel" (positional) or "velocity" (Eq. (11), incremental).
    derivative: "error" or "measurement"; derivative_source: "difference" (backward
    difference of the sampled signal) or "measured" (the sensors' velocity). Tf >= 0:
    derivative filter time constant [s]. KT >= 0: back-calculation gain [1/s] (needs
    limits). u_min/u_max: command limits (None: none, or the model's, see
    :func:`output_limits`). model: an optional Robot, used only for default limits.
    output_kind: "torque" [N m] or "voltage" [V]. Presets: :meth:`P`, :meth:`PI`,
    :meth:`PD`, :meth:`from_time_constants`, :meth:`scorbot_table5`.
    """

    Kp: Any
    Ki: Any = 0.0
    Kd: Any = 0.0
    Ts: float = 1e-3
    form: str = "parallel"
    derivative: str = "error"
    derivative_source: str = "difference"
    Tf: Any = 0.0
    KT: Any = 0.0
    u_min: Any = None
    u_max: Any = None
    model: Any = None
    output_kind: str = "torque"

    name: ClassVar[str] = "pid"

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "Ts", check_period(self.Ts))
        s(self, "Kp", gain_vector(self.Kp, None, "Kp"))
        s(self, "Ki", gain_vector(self.Ki, None, "Ki", allow_zero=True))
        s(self, "Kd", gain_vector(self.Kd, None, "Kd", allow_zero=True))
        s(self, "Tf", gain_vector(self.Tf, None, "Tf", allow_zero=True))
        s(self, "KT", gain_vector(self.KT, None, "KT", allow_zero=True))
        choice("form", self.form, ("parallel", "velocity"))
        choice("derivative", self.derivative, ("error", "measurement"))
        choice("derivative_source", self.derivative_source, ("difference", "measured"))
        output_kind(self.output_kind)
        if self.model is not None:
            check_model(self.model)
        lo, hi = output_limits(self.u_min, self.u_max, self.model, self.output_kind)
        s(self, "u_min", lo)
        s(self, "u_max", hi)
        if np.any(self.KT > 0) and lo is None:
            raise ValidationError("KT", "back-calculation anti-windup needs u_min/u_max limits")
        n = self.model.n if self.model is not None else None
        if n is not None:
            for f in ("Kp", "Ki", "Kd", "Tf", "KT"):
                per_joint(getattr(self, f), n, f)
        # flags for the kernel (not fields)
        s(self, "_velocity", self.form == "velocity")
        s(self, "_on_error", self.derivative == "error")
        s(self, "_measured", self.derivative_source == "measured")
        s(self, "_filtered", bool(np.any(self.Tf > 0)))
        s(self, "_limited", lo is not None)
        s(
            self,
            "_literal",  # Eq. (11) stencil applies as printed
            self._velocity and self._on_error and not self._measured and not self._filtered,
        )

    # ------------------------------------------------------------------ presets
    @classmethod
    def P(cls, Kp: Any, **kw: Any) -> PID:
        """Proportional control, ``u = Kp e`` (lecture)."""
        return cls(Kp=Kp, Ki=0.0, Kd=0.0, **kw)

    @classmethod
    def PI(cls, Kp: Any, Ki: Any, **kw: Any) -> PID:
        """``u = Kp e + Ki int e`` (lecture)."""
        return cls(Kp=Kp, Ki=Ki, Kd=0.0, **kw)

    @classmethod
    def PD(cls, Kp: Any, Kd: Any, **kw: Any) -> PID:
        """``u = Kp e + Kd e'`` (lecture)."""
        return cls(Kp=Kp, Ki=0.0, Kd=Kd, **kw)

    @classmethod
    def from_time_constants(cls, Kp: Any, Ti: Any = math.inf, Td: Any = 0.0, **kw: Any) -> PID:
        """Standard (ISA) form ``Kp (e + 1/Ti int e + Td e')``: ``Ki = Kp/Ti``, ``Kd = Kp Td``.
        ``Ti = inf`` drops the integral."""
        Kp_ = gain_vector(Kp, None, "Kp")
        Ti_ = np.atleast_1d(np.asarray(Ti, dtype=float))
        if np.any(np.isnan(Ti_)) or np.any(Ti_ <= 0):
            raise ValidationError("Ti", f"must be positive (s; inf for no integral), got {Ti!r}")
        Td_ = gain_vector(Td, None, "Td", allow_zero=True)
        return cls(Kp=Kp_, Ki=Kp_ / Ti_, Kd=Kp_ * Td_, **kw)

    @classmethod
    def scorbot_table5(
        cls, model: Any = None, Ts: float = 1e-3, *, scale: float = 1.0, **kw: Any
    ) -> PID:
        """The SCORBOT paper's anti-windup PID, Eq. (11) with the gains of Table 5
        (base/shoulder/elbow), voltage output limited to +-19.1 V (the paper's output
        universe, Table 4). ``scale`` multiplies Kp (Ti, Td, KT kept); other keywords
        override the PID's fields (e.g. ``derivative_source="measured"``)."""
        opts: dict[str, Any] = dict(
            KT=[2.018, 1.401, 2.062],
            form="velocity",
            output_kind="voltage",
            u_min=-19.1,
            u_max=19.1,
            Ts=Ts,
            model=model,
        )
        opts.update(kw)
        return cls.from_time_constants(
            Kp=np.array([140.0, 110.0, 80.0]) * scale,
            Ti=[0.17, 0.2, 0.2],
            Td=[0.22, 0.182, 0.2],
            **opts,
        )

    # ------------------------------------------------------------------ interface
    @property
    def output(self) -> str:  # type: ignore[override]
        return self.output_kind

    @property
    def mode(self) -> str:
        """ "P", "PI", "PD" or "PID", from which gains are non-zero."""
        i = bool(np.any(self.Ki > 0))
        d = bool(np.any(self.Kd > 0))
        return "P" + ("I" if i else "") + ("D" if d else "")

    def init_state(self, ctx: SimContext) -> PIDState:
        n = ctx.n
        if self.model is not None:
            check_n(ctx, self.model.n, "the PID's model")
        Kp, Ki, Kd, Tf, KT = (
            per_joint(getattr(self, f), n, f) for f in ("Kp", "Ki", "Kd", "Tf", "KT")
        )
        lo = np.full(n, -np.inf) if self.u_min is None else per_joint(self.u_min, n, "u_min")
        hi = np.full(n, np.inf) if self.u_max is None else per_joint(self.u_max, n, "u_max")
        T = self.Ts
        a = Tf / (Tf + T)
        P = np.array(
            [
                Kp,
                Ki * T,
                Kd * (1.0 - a),  # gain on the backward difference (filter: backward Euler)
                a,
                KT * T,
                lo,
                hi,
                Kp + Ki * T + Kd / T,  # Eq. (11): Kp (1 + T/Ti + Td/T)
                -(Kp + 2.0 * Kd / T),  # -Kp (1 + 2 Td/T)
                Kd / T,  # Kp Td/T
            ]
        )
        return PIDState(P, n)

    def step(self, state: PIDState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        u, sat = _pid_step(
            r.q, r.qd, y.q, y.qd, state.P, state.S, self._velocity, self._on_error,
            self._measured, self._literal, self._filtered, self._limited, state.first, self.Ts,
        )  # fmt: skip
        state.first = False
        if sat:
            state.sat_samples += 1
        return u

    def stats(self, state: PIDState) -> dict[str, Any]:
        return {"saturated_samples": state.sat_samples}
