"""Computed-torque control (inverse dynamics + PD or PID outer loop).

Sources:

* Thesis (``thesis-2dof-computed-torque-adaptive.txt``), (III.9)-(III.22) and (III.14):
  ``tau = M(q) (qd'' + Kv e' + Kp e) + N(q, q')``, error dynamics
  ``e'' + Kv e' + Kp e = 0`` (III.15); critically damped ``Kv = 2 sqrt(Kp)`` (III.22).
  PID outer loop (III.32)-(III.34): ``v = qd'' + Kv e' + Kp e + Ki eps``, ``eps' = e``,
  characteristic polynomial ``s^3 + Kv s^2 + Kp s + Ki`` per joint, stable iff
  ``Ki < Kp Kv`` (Routh; the extracted (III.33) lost the minus sign of ``-Kv``).
* SCORBOT paper (``paper-scorbot-four-controllers.txt``), Eq. (6)-(8) and Table 2
  (Kp 4000/12000/16000, Kv 0.8/0.2/0.2): ``tau = M_hat (qd'' + Kv e' + Kp e) + C_hat +
  G_hat + F_hat(q')``.
* Textbook (8.60)-(8.69); Stanford thesis 3.1 (10 % inertia mismatch, Kp = 100, Kv = 20).

Implementation: ``tau = model.inverse_dynamics(q, q', v)``, i.e. Pinocchio's RNEA
(``M_hat v + C_hat q' + g_hat``) plus the model's friction ``F_hat(q')`` (computed in a
compiled kernel with the same formula as ``Robot.friction``) unless
``friction_compensation=False``, ``v`` the outer-loop acceleration. For arms with motors
the simulator's torque command goes through the current loop, and the link then also
carries the reflected rotor inertia ``N^2 Jm`` and rotor friction ``N^2 Bm q'``;
``include_rotor=True`` (default) adds ``diag(N^2 Jm) v + N^2 Bm q'`` so that the
cancellation is exact. Measured ``q, q'`` are used throughout.

Table 2's velocity gains are far below critical damping (zeta = Kv / (2 sqrt(Kp)) =
0.0063 / 0.00091 / 0.00079): :meth:`ComputedTorque.report` gives the implied damping ratios
and the sampled-data closed-loop poles of the ideal double integrator with zero-order hold,
whose spectral radius exceeds 1 for all three joints at Ts = 1 ms: with those gains the
exactly linearized loop is unstable unless the plant supplies the damping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from .. import analysis
from .base import Controller, Measurement, Reference, SimContext, check_period, gain_vector
from .pid import check_model, check_n, njit

__all__ = ["ComputedTorque", "critically_damped", "sampled_poles", "KnownTerms"]


@njit
def _outer_loop(rq, rqd, rqdd, q, qd, Kp, Kv, KiT, I, has_i):  # noqa: E741
    """v = qd'' + Kv e' + Kp e (+ Ki int e, the integral I updated in place)."""
    n = q.size
    v = np.empty(n)
    for j in range(n):
        e = rq[j] - q[j]
        v[j] = rqdd[j] + Kv[j] * (rqd[j] - qd[j]) + Kp[j] * e
        if has_i:
            I[j] += KiT[j] * e
            v[j] += I[j]
    return v


@njit
def _add_known(tau, a, qd, rot, rot_b, Fv, Fcp, Fcn, ivs, use_rot, use_fric):
    """tau + diag(N^2 Jm) a + N^2 Bm qd + F(qd), F as :meth:`armbench.robot.Robot.friction`."""
    n = tau.size
    out = np.empty(n)
    for j in range(n):
        t = tau[j]
        w = qd[j]
        if use_rot:
            t += rot[j] * a[j] + rot_b[j] * w
        if use_fric:
            t += Fv[j] * w + (Fcp[j] if w >= 0.0 else Fcn[j]) * math.tanh(w * ivs)
        out[j] = t
    return out


class KnownTerms:
    """The terms a model-based controller adds to its rigid-body torque as known: the
    reflected rotor inertia ``N^2 Jm`` times an acceleration and rotor friction
    ``N^2 Bm qd`` (``include_rotor``, arms with motors), and the model's joint friction
    ``F(qd) = Fv qd + Fc(sign qd) tanh(qd / coulomb_velocity)`` (``friction``).
    ``rotor_inertia=False`` leaves the inertia term out (for a controller whose Pinocchio
    model already carries it as armature)."""

    def __init__(
        self, model: Any, include_rotor: bool, friction: bool, *, rotor_inertia: bool = True
    ):
        rot = np.array(model.reflected_inertia, dtype=float)
        self.rot = rot if rotor_inertia else np.zeros_like(rot)
        self.rot_b = np.array([0.0 if a is None else a.reflected_damping for a in model.actuators])
        self.use_rot = bool(include_rotor and np.any(rot > 0))
        has_f = bool(np.any(model.Fv) or np.any(model.Fc_pos) or np.any(model.Fc_neg))
        self.use_fric = bool(friction and has_f)
        self.Fv = np.array(model.Fv, dtype=float)
        self.Fcp = np.array(model.Fc_pos, dtype=float)
        self.Fcn = np.array(model.Fc_neg, dtype=float)
        self.ivs = 1.0 / model.coulomb_velocity
        self.any = self.use_rot or self.use_fric

    def add(self, tau: np.ndarray, a: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """A new array: ``tau`` plus the known terms at acceleration ``a``, speed ``qd``."""
        if not self.any:
            return tau.copy()
        return _add_known(
            tau, a, qd, self.rot, self.rot_b, self.Fv, self.Fcp, self.Fcn, self.ivs,
            self.use_rot, self.use_fric,
        )  # fmt: skip


def critically_damped(Kp: Any) -> np.ndarray:
    """``Kv = 2 sqrt(Kp)``, the critically damped velocity gain (thesis (III.22),
    textbook (8.69))."""
    return 2.0 * np.sqrt(gain_vector(Kp, None, "Kp"))


def sampled_poles(Kp: float, Kv: float, Ts: float, Ki: float = 0.0) -> np.ndarray:
    """Closed-loop poles (z-plane) of one exactly linearized joint: the double integrator
    ``e'' = -v`` with ``v`` held over each sample (zero-order hold) and
    ``v_k = Kv e'_k + Kp e_k (+ Ki eps_k)``, ``eps_{k+1} = eps_k + Ts e_{k+1}``."""
    T = float(Ts)
    if Ki == 0.0:
        A = np.array(
            [[1.0 - Kp * T * T / 2, T - Kv * T * T / 2], [-Kp * T, 1.0 - Kv * T]], dtype=float
        )
    else:
        # state (e, e', eps), eps updated with the new error (backward rectangle)
        Ad = np.array(
            [
                [1.0 - Kp * T * T / 2, T - Kv * T * T / 2, -Ki * T * T / 2],
                [-Kp * T, 1.0 - Kv * T, -Ki * T],
                [0.0, 0.0, 1.0],
            ]
        )
        A = Ad.copy()
        A[2] = Ad[2] + T * Ad[0]
    return np.linalg.eigvals(A)


class ComputedTorqueState:
    __slots__ = ("I", "data")

    def __init__(self, n: int, data: Any):
        self.I = np.zeros(n)
        self.data = data


@dataclass(frozen=True)
class ComputedTorque(Controller):
    """``tau = M_hat(q) v + C_hat(q, q') q' + g_hat(q) + F_hat(q')``,
    ``v = qd'' + Kv e' + Kp e (+ Ki int e)``.

    model: the controller's Robot (exact: the plant itself; estimated:
    ``robot.perturbed(inertia=1.1)`` etc.). Kp > 0 [1/s^2], Kv >= 0 [1/s], Ki >= 0 [1/s^3]
    (unit-inertia outer-loop gains, scalars or per joint; Ki > 0 needs Ki < Kp Kv).
    friction_compensation: include the model's friction; include_rotor: add the
    reflected rotor inertia and friction of the model's actuators.
    Presets: :meth:`critical`, :meth:`scorbot_table2`.
    """

    model: Any
    Kp: Any
    Kv: Any
    Ki: Any = 0.0
    Ts: float = 1e-3
    friction_compensation: bool = True
    include_rotor: bool = True

    name: ClassVar[str] = "computed-torque"
    output: ClassVar[str] = "torque"

    def __post_init__(self) -> None:
        s = object.__setattr__
        m = check_model(self.model)
        n = m.n
        s(self, "Ts", check_period(self.Ts))
        s(self, "Kp", gain_vector(self.Kp, n, "Kp"))
        s(self, "Kv", gain_vector(self.Kv, n, "Kv", allow_zero=True))
        s(self, "Ki", gain_vector(self.Ki, n, "Ki", allow_zero=True))
        has_i = bool(np.any(self.Ki > 0))
        if has_i:
            analysis.require_pid_routh(self.Kp, self.Kv, self.Ki)
        s(self, "_has_i", has_i)
        s(self, "_KiT", self.Ki * self.Ts)
        s(self, "_known", KnownTerms(m, self.include_rotor, self.friction_compensation))

    @classmethod
    def critical(cls, model: Any, Kp: Any, **kw: Any) -> ComputedTorque:
        """Critically damped PD outer loop, ``Kv = 2 sqrt(Kp)``."""
        return cls(model=model, Kp=Kp, Kv=critically_damped(Kp), **kw)

    @classmethod
    def stanford(
        cls, model: Any = None, *, inertia_error: float = 1.1, **kw: Any
    ) -> ComputedTorque:
        """The Stanford-arm thesis's computed torque (section 4, Eq. 3.1): Kp = 100,
        Kv = 20 (critically damped), with the controller's inertia model off by 10 %
        (``inertia_error``); ``model`` defaults to the built-in Stanford arm."""
        if model is None:
            from ..robots import load

            model = load("stanford")
        if inertia_error != 1.0:
            model = model.perturbed(inertia=inertia_error, name=f"{model.name} (model)")
        return cls(model=model, Kp=100.0, Kv=20.0, **kw)

    @classmethod
    def scorbot_table2(cls, model: Any = None, **kw: Any) -> ComputedTorque:
        """The SCORBOT paper's gains, Table 2 (Kp 4000/12000/16000, Kv 0.8/0.2/0.2);
        ``model`` defaults to the built-in SCORBOT-ER V plus (an exact model)."""
        if model is None:
            from ..robots import load

            model = load("scorbot-er-v-plus")
        return cls(model=model, Kp=[4000.0, 12000.0, 16000.0], Kv=[0.8, 0.2, 0.2], **kw)

    @property
    def damping_ratio(self) -> np.ndarray:
        """``zeta = Kv / (2 sqrt(Kp))`` per joint, of ``e'' + Kv e' + Kp e = 0``."""
        return self.Kv / (2.0 * np.sqrt(self.Kp))

    def report(self) -> list[dict[str, Any]]:
        """Per joint: ``wn = sqrt(Kp)``, ``zeta``, the continuous-time poles, and the
        sampled-data poles at ``Ts`` (:func:`sampled_poles`) with their spectral radius."""
        out = []
        for j in range(self.model.n):
            kp, kv, ki = float(self.Kp[j]), float(self.Kv[j]), float(self.Ki[j])
            zc = sampled_poles(kp, kv, self.Ts, ki)
            cont = np.roots([1.0, kv, kp, ki] if ki > 0 else [1.0, kv, kp])
            out.append(
                {
                    "joint": j,
                    "wn": float(np.sqrt(kp)),
                    "zeta": float(kv / (2.0 * np.sqrt(kp))),
                    "poles": cont.tolist(),
                    "sampled_poles": zc.tolist(),
                    "spectral_radius": float(np.max(np.abs(zc))),
                    "sampled_stable": bool(np.max(np.abs(zc)) < 1.0),
                }
            )
        return out

    def init_state(self, ctx: SimContext) -> ComputedTorqueState:
        check_n(ctx, self.model.n, "the controller's model")
        return ComputedTorqueState(ctx.n, self.model.model.createData())

    def step(
        self, state: ComputedTorqueState, t: float, y: Measurement, r: Reference
    ) -> np.ndarray:
        v = _outer_loop(
            r.q, r.qd, r.qdd, y.q, y.qd, self.Kp, self.Kv, self._KiT, state.I, self._has_i
        )
        tau = pin.rnea(self.model.model, state.data, y.q, y.qd, v)
        return self._known.add(tau, v, y.qd)
