"""PID with gravity compensation: the industrial robot controller of the lecture.

Source: ``lecture-robot-control.txt``, "Industrial robots: PID-control system with gravity
compensation"::

    tau = Kp E + Kv E' + Ki int E dt + G_hat(Theta)

with ``E = Theta_d - Theta`` and ``G_hat`` the gravity torque of the controller's model. The
slide as extracted starts the right-hand side with a stray ``Theta_d'`` term that has the
wrong units (rad/s added to N m) and is dropped here.

Discretization: ``E' = qd_ref - qd`` from the sensors' velocity (the robot's tachometer or
velocity estimate), the integral by the backward rectangle ``I(k) = I(k-1) + Ki Ts E(k)``.
With command limits (``u_min``/``u_max``) and ``KT > 0`` the integral is corrected by
back-calculation exactly as in :mod:`armbench.controllers.pid`. ``gravity_at="reference"``
evaluates ``G_hat`` at the reference instead of the measurement (a pure feed-forward).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from .base import Controller, Measurement, Reference, SimContext, check_period, gain_vector
from .pid import check_model, check_n, choice, njit, output_limits, per_joint

__all__ = ["PIDGravity"]


@njit
def _pid_g(rq, rqd, q, qd, g, Kp, Kv, KiT, I, limited, lo, hi, KTT):  # noqa: E741
    """u = Kp e + Kv e' + I + g (I += Ki Ts e, back-calculation when limited); returns
    (u, saturated)."""
    n = q.size
    u = np.empty(n)
    sat = False
    for j in range(n):
        e = rq[j] - q[j]
        I[j] += KiT[j] * e
        uj = Kp[j] * e + Kv[j] * (rqd[j] - qd[j]) + I[j] + g[j]
        if limited:
            es = min(max(uj, lo[j]), hi[j]) - uj
            if es != 0.0:
                sat = True
                I[j] += KTT[j] * es
                uj = min(max(uj + KTT[j] * es, lo[j]), hi[j])
        u[j] = uj
    return u, sat


class PIDGravityState:
    __slots__ = ("I", "data", "sat_samples")

    def __init__(self, n: int, data: Any):
        self.I = np.zeros(n)
        self.data = data
        self.sat_samples = 0


@dataclass(frozen=True)
class PIDGravity(Controller):
    """``tau = Kp e + Kv e' + Ki int e + g_hat(q)`` per joint (lecture, industrial practice).

    model: the controller's Robot (its gravity torque is ``g_hat``; give
    ``robot.perturbed(...)`` for an imperfect one). Kp > 0 [N m/rad], Kv >= 0
    [N m s/rad], Ki >= 0 [N m/(rad s)], scalars or per joint. gravity_at: "measured"
    (``g_hat(q)``) or "reference" (``g_hat(q_ref)``). u_min/u_max: optional torque limits;
    KT >= 0 [1/s]: back-calculation anti-windup gain (needs limits).
    """

    model: Any
    Kp: Any
    Kv: Any
    Ki: Any = 0.0
    Ts: float = 1e-3
    gravity_at: str = "measured"
    u_min: Any = None
    u_max: Any = None
    KT: Any = 0.0

    name: ClassVar[str] = "pid-gravity"
    output: ClassVar[str] = "torque"

    def __post_init__(self) -> None:
        s = object.__setattr__
        check_model(self.model)
        n = self.model.n
        s(self, "Ts", check_period(self.Ts))
        s(self, "Kp", gain_vector(self.Kp, n, "Kp"))
        s(self, "Kv", gain_vector(self.Kv, n, "Kv", allow_zero=True))
        s(self, "Ki", gain_vector(self.Ki, n, "Ki", allow_zero=True))
        s(self, "KT", gain_vector(self.KT, n, "KT", allow_zero=True))
        choice("gravity_at", self.gravity_at, ("measured", "reference"))
        lo, hi = output_limits(self.u_min, self.u_max, None, "torque")
        if lo is not None:
            lo, hi = per_joint(lo, n, "u_min"), per_joint(hi, n, "u_max")
        elif np.any(self.KT > 0):
            from ..errors import ValidationError

            raise ValidationError("KT", "back-calculation anti-windup needs u_min/u_max limits")
        s(self, "u_min", lo)
        s(self, "u_max", hi)
        s(self, "_KiT", self.Ki * self.Ts)
        s(self, "_KTT", self.KT * self.Ts)

    def init_state(self, ctx: SimContext) -> PIDGravityState:
        check_n(ctx, self.model.n, "the controller's model")
        return PIDGravityState(ctx.n, self.model.model.createData())

    def step(self, state: PIDGravityState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        qg = y.q if self.gravity_at == "measured" else r.q
        g = pin.computeGeneralizedGravity(self.model.model, state.data, qg)
        limited = self.u_min is not None
        lo, hi = (self.u_min, self.u_max) if limited else (self.Kp, self.Kp)  # unused if not
        u, sat = _pid_g(
            r.q, r.qd, y.q, y.qd, g, self.Kp, self.Kv, self._KiT, state.I, limited, lo, hi,
            self._KTT,
        )  # fmt: skip
        if sat:
            state.sat_samples += 1
        return u

    def stats(self, state: PIDGravityState) -> dict[str, Any]:
        return {"saturated_samples": state.sat_samples}
