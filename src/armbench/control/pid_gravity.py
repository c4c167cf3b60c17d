"""PID with gravity compensation: the industrial robot controller of the lecture.

Source: the lecture "Introduction to Robotics, Lecture 10 (Technical Aspects of Multimodal
Systems)", "Industrial robots: PID-control system with gravity
compensation"::

    tau = Kp E + Kv E' + Ki int E dt + G_hat(Theta)

with ``E = Theta_d - Theta`` and ``G_hat`` the gravity torque of the controller's model
(the slide's velocity gain ``Kv`` is the field ``Kd`` here). The
slide as extracted starts the right-hand side with a stray ``Theta_d'`` term that has the
wrong units (rad/s added to N m) and is dropped here.

Discretization: ``E' = qd_ref - qd`` from the sensors' velocity (the robot's tachometer or
velocity estimate), the integral by the backward rectangle ``I(k) = I(k-1) + Ki Ts E(k)``.
With command limits (``u_min``/``u_max``) and ``KT > 0`` the integral is corrected by
back-calculation exactly as in :mod:`armbench.control.pid`. ``gravity_at="reference"``
evaluates ``G_hat`` at the reference instead of the measurement (a pure feed-forward).
``G_hat`` is the compiled :func:`armbench.model.chain.rnea` at zero speed and acceleration, so
the whole step is one compiled function (:func:`pid_gravity_step`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from armbench.control import params
from armbench.control.base import (
    SimContext,
    check_n,
    output_limits,
    per_joint,
)
from armbench.control.kernel import KernelController, KernelState
from armbench.control.params import Gain, limit, param
from armbench.model.chain import RNEAWork, chain, gravity_a0, rnea
from armbench.model.robot import Robot
from armbench.util.errors import ValidationError
from armbench.util.jit import njit

__all__ = ["PIDGravity", "PIDGParams", "PIDGMemory", "pid_gravity_step"]


class PIDGParams(NamedTuple):
    """Per-run constants of :func:`pid_gravity_step`."""

    Kp: np.ndarray
    Kd: np.ndarray
    KiT: np.ndarray  # Ki Ts
    KTT: np.ndarray  # KT Ts
    lo: np.ndarray
    hi: np.ndarray
    limited: bool
    at_reference: bool  # gravity_at == "reference"
    chain: np.ndarray  # the model's chain records (armbench.model.chain.CHAIN)
    a0: np.ndarray  # gravity as a base acceleration


class PIDGMemory(NamedTuple):
    """The integral per joint and the saturated-sample count (updated in place), and the
    scratch memory of the gravity torque."""

    I: np.ndarray  # noqa: E741
    sat_samples: np.ndarray  # (1,) int64
    g: np.ndarray
    work: RNEAWork


@njit
def pid_gravity_step(p, s, k, t, Ts, y, F, ref, u):  # pragma: no cover
    """u = Kp e + Kd e' + I + g_hat (I += Ki Ts e, back-calculation when limited)."""
    y_q, y_qd = y.q, y.qd
    r = ref[0]
    r_q, r_qd = r.q, r.qd
    w = s.work
    rnea(p.chain, p.a0, w, r_q if p.at_reference else y_q, w.zero, w.zero, 1.0, s.g)
    sat = False
    for j in range(u.size):
        e = r_q[j] - y_q[j]
        s.I[j] += p.KiT[j] * e
        uj = p.Kp[j] * e + p.Kd[j] * (r_qd[j] - y_qd[j]) + s.I[j] + s.g[j]
        if p.limited:
            es = min(max(uj, p.lo[j]), p.hi[j]) - uj
            if es != 0.0:
                sat = True
                s.I[j] += p.KTT[j] * es
                uj = min(max(uj + p.KTT[j] * es, p.lo[j]), p.hi[j])
        u[j] = uj
    if sat:
        s.sat_samples[0] += 1


@dataclass(frozen=True, eq=False)
class PIDGravity(KernelController):
    """``tau = Kp e + Kd e' + Ki int e + g_hat(q)`` per joint (lecture, industrial practice).

    model: the controller's Robot (its gravity torque is ``g_hat``; give
    ``robot.perturbed(...)`` for an imperfect one). Kp > 0 [N m/rad], Kd >= 0
    [N m s/rad], Ki >= 0 [N m/(rad s)], scalars or per joint. gravity_at: "measured"
    (``g_hat(q)``) or "reference" (``g_hat(q_ref)``). u_min/u_max: optional torque limits;
    KT >= 0 [1/s]: back-calculation anti-windup gain (needs limits).
    """

    model: Robot = params.model()
    Kp: Gain = param(unit="N m/rad", text="proportional gain", lo=0.0, strict=True)
    Kd: Gain = param(unit="N m s/rad", text="derivative gain", lo=0.0)
    Ki: Gain = param(0.0, unit="N m/(rad s)", text="integral gain", lo=0.0)
    gravity_at: str = param(
        "measured", kind="choice", choices=("measured", "reference"),
        text="where g(q) is evaluated",
    )  # fmt: skip
    u_min: Gain | None = limit("lower")
    u_max: Gain | None = limit("upper")
    KT: Gain = param(
        0.0, unit="1/s", text="back-calculation anti-windup gain (needs limits)", lo=0.0
    )

    name: ClassVar[str] = "pid-gravity"
    summary: ClassVar[str] = "PID plus the model's gravity torque, per joint (industrial practice)."
    kernel: ClassVar[Any] = pid_gravity_step

    def __post_init__(self) -> None:
        super().__post_init__()
        s = object.__setattr__
        n = self.model.n
        lo, hi = output_limits(self.u_min, self.u_max, None, "torque")
        if lo is not None:
            lo, hi = per_joint(lo, n, "u_min"), per_joint(hi, n, "u_max")
        elif np.any(self.KT > 0):
            raise ValidationError("KT", "back-calculation anti-windup needs u_min/u_max limits")
        s(self, "u_min", lo)
        s(self, "u_max", hi)

    def kernel_init(self, ctx: SimContext) -> tuple[Any, Any]:
        check_n(ctx, self.model.n, "the controller's model")
        n = self.model.n
        limited = self.u_min is not None
        params = PIDGParams(
            Kp=np.array(self.Kp),
            Kd=np.array(self.Kd),
            KiT=self.Ki * self.Ts,
            KTT=self.KT * self.Ts,
            lo=np.array(self.u_min if limited else np.full(n, -np.inf), dtype=float),
            hi=np.array(self.u_max if limited else np.full(n, np.inf), dtype=float),
            limited=limited,
            at_reference=self.gravity_at == "reference",
            chain=chain(self.model),
            a0=gravity_a0(self.model),
        )
        memory = PIDGMemory(
            I=np.zeros(n), sat_samples=np.zeros(1, np.int64), g=np.zeros(n),
            work=RNEAWork.alloc(n),
        )  # fmt: skip
        return params, memory

    def stats(self, state: KernelState) -> dict[str, Any]:
        return {"saturated_samples": int(state.memory.sat_samples[0])}
