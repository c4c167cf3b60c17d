"""Slotine-Li adaptive control (no acceleration measurement needed).

Source: J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators",
Int. J. Robotics Research 6(3), 1987 (also Slotine & Li, *Applied Nonlinear Control*,
1991, section 9.2); the 2-link thesis (the thesis "Control of a robot manipulator")
compares it implicitly through its adaptive computed-torque chapter, whose restrictions
(``q''`` measured, ``M_a`` invertible) this law removes. With ``e = q_d - q``::

    s = e' + Lambda e,   qr' = qd' + Lambda e,   qr'' = qd'' + Lambda e'
    tau = Y(q, q', qr', qr'') phi_hat + K s
    phi_hat' = Gamma Y^T s

where ``Y(q, q', qr', qr'') phi = M(q) qr'' + C(q, q') qr' + g(q)``. With
``V = 1/2 s^T M s + 1/2 phi_tilde^T Gamma^-1 phi_tilde`` and ``M' - 2C`` skew-symmetric,
``V' = -s^T K s <= 0``.

The regressor: Pinocchio's ``computeJointTorqueRegressor(q, v, a)`` gives
``Y(q, v, a) phi = M a + h(q, v) + g`` with ``h(q, v) = C(q, v) v``, a quadratic form in
``v``. For the Christoffel-symbol ``C`` (which is also Pinocchio's
``computeCoriolisMatrix``; ``tests/test_adaptive.py`` checks both against
finite differences of ``M(q)``) ``C(q, a) b`` is a symmetric bilinear form
``Gamma(a, b)`` with ``h(v) = Gamma(v, v)``, so by polarization
``C(q, q') qr' = 1/4 [h(q' + qr') - h(q' - qr')]``. Choosing the weights so that the
gravity and inertia terms also come out once gives an exact two-call construction::

    Y_SL = 2 Y(q, (q' + qr') / sqrt(8), qr'') - Y(q, (q' - qr') / 2, qr'')

(``2 h((a+b)/sqrt 8) - h((a-b)/2) = 1/4 [h(a+b) - h(a-b)]``, ``2 M qr'' - M qr'' =
M qr''``, ``2 g - g = g``). It is exact, not a finite-difference approximation.

Implementation: one compiled kernel per sample (:func:`sl_step`, a
:class:`~armbench.control.kernel.KernelController`), nothing allocated: the compiled form
of that construction (:func:`armbench.model.chain.sl_regressor`, the two motions summed per
body before one backward pass, for "links" reduced to one column per link;
:func:`slotine_li_regressor` is the Pinocchio form the tests hold it to), the torque, and
the update through
:func:`armbench.control.adaptive.project_update` (the adaptive laws' one projected
gradient step).

Parameters: as :mod:`armbench.control.adaptive` (``"links"``: the link masses with
the model's link shapes; ``"full"``: all 10 n standard parameters). ``mass_floor``
projects the link masses to ``>= mass_floor * m0`` ("links"; a box projection that never
increases the parameter error when the true masses lie inside it). Friction and the rotor
(reflected inertia ``N^2 Jm qr''`` and friction ``N^2 Bm q'``) are compensated as known
terms, not adapted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np
import pinocchio as pin

from armbench.control import params
from armbench.control.adaptive import (
    Parametrization,
    adaptation_gains,
    gamma_param,
    log_estimate,
    mass_floor_param,
    parameters_param,
    project_update,
    record_param,
    regressor_transpose,
)
from armbench.control.base import SimContext, check_n
from armbench.control.computed_torque import KnownTerms, add_known, friction_param, rotor_param
from armbench.control.kernel import KernelController, KernelState
from armbench.control.params import Gain, param
from armbench.model.chain import RegressorWork, chain, gravity_a0, sl_regressor
from armbench.model.robot import Robot
from armbench.util.jit import njit

__all__ = ["SLMemory", "SLParams", "SlotineLi", "sl_step", "slotine_li_regressor"]

_C1 = 1.0 / math.sqrt(8.0)


def slotine_li_regressor(
    model: Any, data: Any, q: np.ndarray, qd: np.ndarray, qr_d: np.ndarray, qr_dd: np.ndarray
) -> np.ndarray:
    """``Y`` with ``Y phi = M(q) qr'' + C(q, q') qr' + g(q)`` (n x 10n), for a Pinocchio
    ``model``/``data`` (two joint-torque-regressor calls, see the module doc): the
    reference the compiled :func:`armbench.model.chain.sl_regressor` is checked against."""
    Y = 2.0 * pin.computeJointTorqueRegressor(model, data, q, (qd + qr_d) * _C1, qr_dd)
    Y -= pin.computeJointTorqueRegressor(model, data, q, (qd - qr_d) * 0.5, qr_dd)
    Y = Y.reshape(q.size, -1)  # (Pinocchio returns a 1-joint arm's regressor as a vector)
    return Y


class SLParams(NamedTuple):
    """Per-run constants of :func:`sl_step`."""

    Lambda: np.ndarray
    K: np.ndarray
    chain: np.ndarray  # the model's chain records (the regressor reads their kinematics)
    a0: np.ndarray  # gravity as a base acceleration
    known: KnownTerms  # rotor inertia (at qr''), rotor friction, joint friction
    basis: np.ndarray  # per-body parameter directions ("links") or none (chain.NO_BASIS)
    gT: np.ndarray  # Gamma Ts per parameter
    mass_index: np.ndarray  # each link mass's place in theta
    floor: np.ndarray  # the link masses' lower bounds
    project: bool


class SLMemory(NamedTuple):
    """The estimate and counters (updated in place), the log, and the scratch memory."""

    theta: np.ndarray
    clips: np.ndarray  # (1,) int64: samples with a mass projected to its floor
    logged: np.ndarray  # (1,) int64: rows of log written
    log: np.ndarray  # (K, p) the estimate after every sample, or (0, p)
    work: RegressorWork
    Y: np.ndarray  # (n, p) Y(q, q', qr', qr'') for theta
    g: np.ndarray  # (p,) Y^T s
    s: np.ndarray  # sliding variable e' + Lambda e
    qr_d: np.ndarray  # qd' + Lambda e
    qr_dd: np.ndarray  # qd'' + Lambda e'


@njit
def sl_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """One Slotine-Li sample: s, qr', qr''; ``u = Y(q, q', qr', qr'') theta + K s`` +
    known terms at qr'' (Y for the adapted set); ``theta += Gamma Ts Y^T s`` (projected)."""
    n = u.size
    y_q, y_qd = y.q, y.qd
    r = ref[0]
    r_q, r_qd, r_qdd = r.q, r.qd, r.qdd
    s, qr_d, qr_dd = m.s, m.qr_d, m.qr_dd
    for j in range(n):
        e = r_q[j] - y_q[j]
        ed = r_qd[j] - y_qd[j]
        s[j] = ed + p.Lambda[j] * e
        qr_d[j] = r_qd[j] + p.Lambda[j] * e
        qr_dd[j] = r_qdd[j] + p.Lambda[j] * ed
    Y, th = m.Y, m.theta
    sl_regressor(p.chain, p.a0, m.work, y_q, y_qd, qr_d, qr_dd, p.basis, Y)
    for i in range(n):
        acc = 0.0
        for c in range(th.size):
            acc += Y[i, c] * th[c]
        u[i] = add_known(p.known, i, acc + p.K[i] * s[i], qr_dd[i], y_qd[i])
    regressor_transpose(Y, s, m.g)
    if project_update(th, m.g, p.gT, p.mass_index, p.floor, p.project, th):
        m.clips[0] += 1
    log_estimate(th, m.log, m.logged)


@dataclass(frozen=True, eq=False)
class SlotineLi(KernelController):
    """Slotine-Li adaptive control, ``tau = Y(q, q', qr', qr'') theta_hat + K s``.

    model: the controller's Robot (kinematics trusted, inertial parameters = the initial
    estimate). Lambda > 0 [1/s], K > 0 [N m s/rad]: per joint or scalar. Gamma > 0:
    adaptation gain, scalar or one per parameter. parameters: "links" or "full";
    mass_floor: fraction of the initial link masses ("links" projection; 0 disables).
    friction_compensation, include_rotor, record: as in AdaptiveComputedTorque.
    """

    model: Robot = params.model(
        text="the controller's model: kinematics trusted, inertias the initial estimate"
    )
    Lambda: Gain = param(unit="1/s", text="sliding-surface slope", lo=0.0, strict=True)
    K: Gain = param(unit="N m s/rad", text="gain on the sliding variable", lo=0.0, strict=True)
    Gamma: Gain = gamma_param()
    parameters: str = parameters_param()
    mass_floor: float = mass_floor_param()
    friction_compensation: bool = friction_param()
    include_rotor: bool = rotor_param()
    record: bool = record_param()

    name: ClassVar[str] = "slotine-li"
    summary: ClassVar[str] = (
        "Slotine-Li adaptive control: sliding variable plus online parameter estimates."
    )
    kernel: ClassVar[Any] = sl_step

    def __post_init__(self) -> None:
        super().__post_init__()
        s = object.__setattr__
        par = Parametrization(self.model, self.parameters, self.mass_floor)
        s(self, "_par", par)
        s(self, "Gamma", adaptation_gains(self.Gamma, par.p))

    @property
    def theta0(self) -> np.ndarray:
        return self._par.theta0.copy()

    def kernel_init(self, ctx: SimContext) -> tuple[SLParams, SLMemory]:
        check_n(ctx, self.model.n, "the controller's model")
        m, par, n = self.model, self._par, self.model.n
        params = SLParams(
            Lambda=np.array(self.Lambda),
            K=np.array(self.K),
            chain=chain(m),
            a0=gravity_a0(m),
            known=KnownTerms.of(m, self.include_rotor, self.friction_compensation),
            basis=par.basis,
            gT=self.Gamma * self.Ts,
            mass_index=par.mass_index,
            floor=par.floor,
            project=bool(par.kind == "links" and self.mass_floor > 0),
        )
        memory = SLMemory(
            theta=par.theta0.copy(),
            clips=np.zeros(1, np.int64),
            logged=np.zeros(1, np.int64),
            log=np.empty((ctx.t.size if self.record else 0, par.p)),
            work=RegressorWork.alloc(n),
            Y=np.zeros((n, par.p)),
            g=np.zeros(par.p),
            s=np.zeros(n),
            qr_d=np.zeros(n),
            qr_dd=np.zeros(n),
        )
        return params, memory

    def stats(self, state: KernelState) -> dict[str, Any]:
        m = state.memory
        out: dict[str, Any] = {
            "theta_final": m.theta.copy(),
            "theta0": self._par.theta0.copy(),
            "clipped_samples": int(m.clips[0]),
        }
        if self.record:
            out["theta"] = m.log[: int(m.logged[0])].copy()
        return out
