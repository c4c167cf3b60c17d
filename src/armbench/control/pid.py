"""The PID family: P, PI, PD and PID per joint, in the parallel (positional) form and in
the discrete velocity form of the SCORBOT paper with back-calculation anti-windup.

Sources:

* Lecture (the lecture "Introduction to Robotics, Lecture 10 (Technical Aspects of Multimodal
Systems)", "P, PI, PD, PID"): ``tau = Kp e + Ki int e dt +
  Kd e'``, with the derivative at sample n taken as ``Kd (e(n) - e(n-1)) / dt``.
* SCORBOT paper (the paper "Trajectory Tracking and Disturbance Rejection Performance Analysis of
Classical and Advanced Controllers for a SCORBOT Robot"), section 3.4, Eq. (11), the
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
from typing import Any, ClassVar, NamedTuple

import numpy as np

from armbench.control import params
from armbench.control.base import (
    SimContext,
    check_n,
    gain_vector,
    output_limits,
    per_joint,
)
from armbench.control.kernel import KernelController, KernelState
from armbench.control.params import Gain, limit, param
from armbench.model.robot import Robot
from armbench.util.errors import ValidationError
from armbench.util.jit import njit

__all__ = ["PID", "PIDParams", "PIDMemory", "pid_step"]


class PIDParams(NamedTuple):
    """Per-run constants of :func:`pid_step`, per joint unless scalar."""

    Kp: np.ndarray
    KiT: np.ndarray  # Ki T
    KdB: np.ndarray  # Kd (1 - a) / T: gain on the backward difference (filter: backward Euler)
    a: np.ndarray  # Tf / (Tf + T)
    KTT: np.ndarray  # KT T
    lo: np.ndarray
    hi: np.ndarray
    q0: np.ndarray  # Eq. (11): Kp (1 + T/Ti + Td/T)
    q1: np.ndarray  # -Kp (1 + 2 Td/T)
    q2: np.ndarray  # Kp Td / T
    velocity: bool  # form == "velocity"
    on_error: bool  # derivative == "error"
    measured: bool  # derivative_source == "measured"
    literal: bool  # Eq. (11) stencil applies as printed
    filtered: bool  # some Tf > 0
    limited: bool  # command limits given
    inv_T: float


class PIDMemory(NamedTuple):
    """What :func:`pid_step` remembers between samples (updated in place)."""

    I: np.ndarray  # noqa: E741 - integral
    D: np.ndarray  # filtered derivative term
    x_prev: np.ndarray  # previous differentiated signal (e or -q)
    e1: np.ndarray  # e(k-1)
    e2: np.ndarray  # e(k-2)
    u_raw: np.ndarray  # accumulated output before the clip (velocity form)
    first: np.ndarray  # (1,) bool: no sample taken yet
    sat_samples: np.ndarray  # (1,) int64: samples with a saturated joint


@njit
def pid_step(p, s, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """One PID sample for every joint (module doc): writes the command into ``u``,
    updates ``s`` (:class:`PIDMemory`) in place; ``p`` is :class:`PIDParams`."""
    y_q, y_qd = y.q, y.qd
    r = ref[0]
    r_q, r_qd = r.q, r.qd
    first = s.first[0]
    sat = False
    for j in range(u.size):
        e = r_q[j] - y_q[j]
        if p.measured:
            dx_T = (r_qd[j] - y_qd[j]) if p.on_error else -y_qd[j]
        else:
            x = e if p.on_error else -y_q[j]
            if first:
                s.x_prev[j] = x
            dx_T = (x - s.x_prev[j]) * p.inv_T  # backward difference
            s.x_prev[j] = x
        if first:
            s.e1[j] = e
            s.e2[j] = e
            s.u_raw[j] = p.Kp[j] * e
        lo, hi = p.lo[j], p.hi[j]
        if not p.velocity:
            D = p.KdB[j] * dx_T
            if p.filtered:
                D += p.a[j] * s.D[j]
            p_term = p.Kp[j] * e
            integral = s.I[j] + p.KiT[j] * e
            uj = p_term + integral + D
            if p.limited:
                es = min(max(uj, lo), hi) - uj  # e_s = sat(u) - u
                if es != 0.0:
                    sat = True
                    integral += p.KTT[j] * es
                    uj = min(max(p_term + integral + D, lo), hi)
            s.I[j] = integral
            s.D[j] = D
        else:
            if p.literal:  # Eq. (11) as printed
                du = p.q0[j] * e + p.q1[j] * s.e1[j] + p.q2[j] * s.e2[j]
            else:
                D = p.KdB[j] * dx_T
                if p.filtered:
                    D += p.a[j] * s.D[j]
                du = p.Kp[j] * (e - s.e1[j]) + p.KiT[j] * e + (D - s.D[j])
                s.D[j] = D
            uj = s.u_raw[j] + du
            if p.limited:
                es = min(max(uj, lo), hi) - uj
                if es != 0.0:
                    sat = True
                    uj += p.KTT[j] * es
                s.u_raw[j] = uj
                uj = min(max(uj, lo), hi)
            else:
                s.u_raw[j] = uj
            s.e2[j] = s.e1[j]
            s.e1[j] = e
        u[j] = uj
    s.first[0] = False
    if sat:
        s.sat_samples[0] += 1


@dataclass(frozen=True, eq=False)
class PID(KernelController):
    """Per-joint PID, ``u = Kp e + Ki int e + Kd e'`` (parallel gains; see the module doc).

    Kp > 0, Ki >= 0, Kd >= 0: scalars or one per joint (units: output per rad, per rad s,
    per rad/s). form: "parallel" (positional) or "velocity" (Eq. (11), incremental).
    derivative: "error" or "measurement"; derivative_source: "difference" (backward
    difference of the sampled signal) or "measured" (the sensors' velocity). Tf >= 0:
    derivative filter time constant [s]. KT >= 0: back-calculation gain [1/s] (needs
    limits). u_min/u_max: command limits (None: none, or the model's, see
    :func:`~armbench.control.base.output_limits`). model: an optional Robot, used
    only for default limits. output_kind: "torque" [N m] or "voltage" [V]. Presets:
    :meth:`P`, :meth:`PI`, :meth:`PD`, :meth:`from_time_constants` (the SCORBOT paper's
    Table 5 PID: :func:`armbench.studies.scorbot_paper.pid_table5`).
    """

    Kp: Gain = param(unit="u/rad", text="proportional gain", lo=0.0, strict=True)
    Ki: Gain = param(0.0, unit="u/(rad s)", text="integral gain", lo=0.0)
    Kd: Gain = param(0.0, unit="u s/rad", text="derivative gain", lo=0.0)
    form: str = param(
        "parallel", kind="choice", choices=("parallel", "velocity"),
        text="positional or incremental law",
    )  # fmt: skip
    derivative: str = param(
        "error", kind="choice", choices=("error", "measurement"),
        text="what is differentiated",
    )  # fmt: skip
    derivative_source: str = param(
        "difference", kind="choice", choices=("difference", "measured"),
        text="backward difference or the sensors' velocity",
    )  # fmt: skip
    Tf: Gain = param(0.0, unit="s", text="derivative filter time constant", lo=0.0)
    KT: Gain = param(
        0.0, unit="1/s", text="back-calculation anti-windup gain (needs limits)", lo=0.0
    )
    u_min: Gain | None = limit("lower", "the model's or none")
    u_max: Gain | None = limit("upper", "the model's or none")
    model: Robot | None = params.model(
        optional=True, text="an optional model of the arm (default limits)"
    )

    name: ClassVar[str] = "pid"
    summary: ClassVar[str] = (
        "Per-joint PID with derivative filter, anti-windup and limits (parallel or velocity)."
    )
    outputs: ClassVar[tuple[str, ...]] = ("torque", "voltage")
    kernel: ClassVar[Any] = pid_step

    def __post_init__(self) -> None:
        super().__post_init__()
        s = object.__setattr__
        lo, hi = output_limits(self.u_min, self.u_max, self.model, self.output)
        s(self, "u_min", lo)
        s(self, "u_max", hi)
        if np.any(self.KT > 0) and lo is None:
            raise ValidationError("KT", "back-calculation anti-windup needs u_min/u_max limits")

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

    # ------------------------------------------------------------------ interface
    @property
    def mode(self) -> str:
        """ "P", "PI", "PD" or "PID", from which gains are non-zero."""
        i = bool(np.any(self.Ki > 0))
        d = bool(np.any(self.Kd > 0))
        return "P" + ("I" if i else "") + ("D" if d else "")

    def kernel_init(self, ctx: SimContext) -> tuple[Any, Any]:
        n = ctx.n
        if self.model is not None:
            check_n(ctx, self.model.n, "the PID's model")
        Kp, Ki, Kd, Tf, KT = (
            np.array(per_joint(getattr(self, f), n, f)) for f in ("Kp", "Ki", "Kd", "Tf", "KT")
        )
        lo = np.full(n, -np.inf) if self.u_min is None else per_joint(self.u_min, n, "u_min")
        hi = np.full(n, np.inf) if self.u_max is None else per_joint(self.u_max, n, "u_max")
        T = self.Ts
        a = Tf / (Tf + T)
        velocity = self.form == "velocity"
        on_error = self.derivative == "error"
        measured = self.derivative_source == "measured"
        filtered = bool(np.any(Tf > 0))
        params = PIDParams(
            Kp=Kp,
            KiT=Ki * T,
            KdB=Kd * (1.0 - a),
            a=a,
            KTT=KT * T,
            lo=np.array(lo, dtype=float),
            hi=np.array(hi, dtype=float),
            q0=Kp + Ki * T + Kd / T,
            q1=-(Kp + 2.0 * Kd / T),
            q2=Kd / T,
            velocity=velocity,
            on_error=on_error,
            measured=measured,
            literal=velocity and on_error and not measured and not filtered,
            filtered=filtered,
            limited=self.u_min is not None,
            inv_T=1.0 / T,
        )
        z = lambda: np.zeros(n)  # noqa: E731
        memory = PIDMemory(
            I=z(), D=z(), x_prev=z(), e1=z(), e2=z(), u_raw=z(),
            first=np.ones(1, dtype=np.bool_), sat_samples=np.zeros(1, dtype=np.int64),
        )  # fmt: skip
        return params, memory

    def stats(self, state: KernelState) -> dict[str, Any]:
        return {"saturated_samples": int(state.memory.sat_samples[0])}
