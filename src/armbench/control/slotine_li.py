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
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from armbench.control.adaptive import Parametrization, adaptation_gains, project_update
from armbench.control.base import (
    Controller,
    Measurement,
    Reference,
    SimContext,
    check_model,
    check_n,
    gain_vector,
)
from armbench.control.computed_torque import KnownTerms
from armbench.util.jit import njit

__all__ = ["SlotineLi", "slotine_li_regressor"]

_C1 = 1.0 / math.sqrt(8.0)


def slotine_li_regressor(
    model: Any, data: Any, q: np.ndarray, qd: np.ndarray, qr_d: np.ndarray, qr_dd: np.ndarray
) -> np.ndarray:
    """``Y`` with ``Y phi = M(q) qr'' + C(q, q') qr' + g(q)`` (n x 10n), for a Pinocchio
    ``model``/``data`` (two joint-torque-regressor calls, see the module doc)."""
    Y = 2.0 * pin.computeJointTorqueRegressor(model, data, q, (qd + qr_d) * _C1, qr_dd)
    Y -= pin.computeJointTorqueRegressor(model, data, q, (qd - qr_d) * 0.5, qr_dd)
    Y = Y.reshape(q.size, -1)  # (Pinocchio returns a 1-joint arm's regressor as a vector)
    return Y


@njit
def _sl_signals(rq, rqd, rqdd, q, qd, lam, c1):
    """Rows: s = e' + Lambda e, the two regressor velocities (q' + qr') c1 and
    (q' - qr') / 2, and qr'' = qd'' + Lambda e'."""
    n = q.size
    out = np.empty((4, n))
    for j in range(n):
        e = rq[j] - q[j]
        ed = rqd[j] - qd[j]
        qr_d = rqd[j] + lam[j] * e
        out[0, j] = ed + lam[j] * e
        out[1, j] = (qd[j] + qr_d) * c1
        out[2, j] = (qd[j] - qr_d) * 0.5
        out[3, j] = rqdd[j] + lam[j] * ed
    return out


@njit
def _sl_law(Y1, Y2, B, use_B, theta, K, s, gT, mass_index, floor, project):
    """Y_SL = 2 Y1 - Y2 (the caller passes Y1 already doubled: Y_SL = Y1 - Y2);
    tau = Y_SL B theta + K s and theta + gT (Y_SL B)^T s (projected); returns
    (tau, theta_new, clipped)."""
    n, r = Y1.shape
    p = theta.size
    phi = np.empty(r)  # B theta
    for c in range(r):
        if use_B:
            acc = 0.0
            for k in range(p):
                acc += B[c, k] * theta[k]
            phi[c] = acc
        else:
            phi[c] = theta[c]
    tau = np.empty(n)
    g = np.zeros(r)
    for i in range(n):
        acc = 0.0
        for c in range(r):
            y = Y1[i, c] - Y2[i, c]
            acc += y * phi[c]
            g[c] += y * s[i]
        tau[i] = acc + K[i] * s[i]
    out, clipped = project_update(theta, g, B, use_B, gT, mass_index, floor, project)
    return tau, out, clipped


@dataclass
class SlotineLiState:
    """Run state of :class:`SlotineLi`: the estimate, Pinocchio data, the count of
    projected samples, the estimate of every sample (``log``, or None) and how many are
    logged (``i``)."""

    theta: np.ndarray
    data: Any
    log: np.ndarray | None
    clips: int = 0
    i: int = 0


@dataclass(frozen=True, eq=False)
class SlotineLi(Controller):
    """Slotine-Li adaptive control, ``tau = Y(q, q', qr', qr'') theta_hat + K s``.

    model: the controller's Robot (kinematics trusted, inertial parameters = the initial
    estimate). Lambda > 0 [1/s], K > 0 [N m s/rad]: per joint or scalar. Gamma > 0:
    adaptation gain, scalar or one per parameter. parameters: "links" or "full";
    mass_floor: fraction of the initial link masses ("links" projection; 0 disables).
    friction_compensation, include_rotor, record: as in AdaptiveComputedTorque.
    """

    model: Any
    Lambda: Any
    K: Any
    Gamma: Any = 1.0
    parameters: str = "links"
    mass_floor: float = 0.1
    friction_compensation: bool = True
    include_rotor: bool = True
    record: bool = True

    name: ClassVar[str] = "slotine-li"

    def __post_init__(self) -> None:
        super().__post_init__()
        s = object.__setattr__
        m = check_model(self.model)
        n = m.n
        s(self, "Lambda", gain_vector(self.Lambda, n, "Lambda"))
        s(self, "K", gain_vector(self.K, n, "K"))
        par = Parametrization(m, self.parameters, float(self.mass_floor))
        s(self, "_par", par)
        s(self, "Gamma", adaptation_gains(self.Gamma, par.p))
        s(self, "_gT", self.Gamma * self.Ts)
        s(self, "_known", KnownTerms.of(m, self.include_rotor, self.friction_compensation))
        s(self, "_project", par.kind == "links" and self.mass_floor > 0)

    @property
    def theta0(self) -> np.ndarray:
        return self._par.theta0.copy()

    def init_state(self, ctx: SimContext) -> SlotineLiState:
        check_n(ctx, self.model.n, "the controller's model")
        log = np.empty((ctx.t.size, self._par.p)) if self.record else None
        return SlotineLiState(self._par.theta0.copy(), self.model.model.createData(), log)

    def step(self, state: SlotineLiState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        st = state
        m, d = self.model.model, st.data
        q, qd = y.q, y.qd
        sig = _sl_signals(r.q, r.qd, r.qdd, q, qd, self.Lambda, _C1)
        qr_dd = sig[3]
        # Y_SL = 2 Y(q, (q' + qr')/sqrt 8, qr'') - Y(q, (q' - qr')/2, qr'')  (module doc)
        # (Pinocchio returns a 1-joint arm's n x 10 regressor as a vector)
        Y1 = 2.0 * pin.computeJointTorqueRegressor(m, d, q, sig[1], qr_dd).reshape(q.size, -1)
        Y2 = pin.computeJointTorqueRegressor(m, d, q, sig[2], qr_dd).reshape(q.size, -1)
        par = self._par
        tau, theta, clipped = _sl_law(
            Y1, Y2, par.B_arr, par.use_B, st.theta, self.K, sig[0], self._gT, par.mass_index,
            par.floor, self._project,
        )  # fmt: skip
        if clipped:
            st.clips += 1
        st.theta = theta
        if st.log is not None:
            st.log[st.i] = theta
            st.i += 1
        return self._known.add(tau, qr_dd, qd)

    def stats(self, state: SlotineLiState) -> dict[str, Any]:
        out: dict[str, Any] = {
            "theta_final": state.theta.copy(),
            "theta0": self._par.theta0.copy(),
            "clipped_samples": state.clips,
        }
        if state.log is not None:
            out["theta"] = state.log[: state.i].copy()
        return out
