"""Control in Cartesian space: the lecture's three methods.

Source: the lecture "Introduction to Robotics, Lecture 10 (Technical Aspects of Multimodal
Systems)", "Control in Cartesian Space - Method I/II/III":

* Method I, "joint-based control with Cartesian trajectory input": the Cartesian path is
  converted into joint space first (inverse kinematics), then any joint controller tracks
  it. :func:`ik_reference` builds that joint reference with
  :func:`armbench.motion.trajectory.to_joint_trajectory` and ``robot.ik``.
* Method II, "Cartesian control via calculation of kinematics": the controller works in
  Cartesian space, with the error computed through the forward kinematics inside the loop.
  :class:`CartesianPD` is the Jacobian-transpose PD with gravity compensation
  (textbook (8.91) with a free environment; Craig's Cartesian "J^T" scheme)::

      tau = J_p(q)^T (Kp e_x + Kd e_x') + g_hat(q) - Kq q'
      e_x = x_ref - fk(q),   e_x' = x_ref' - J_p(q) q'

* Method III, "Cartesian control via calculation of the inverse Jacobian": no explicit
  joint-space conversion of the path; a resolved-rate loop maps the Cartesian velocity
  demand through the damped least-squares inverse of the Jacobian (Siciliano Eq. 3.84;
  Wampler 1986) and a joint velocity servo follows it (:class:`ResolvedRate`)::

      qc' = J_p^T (J_p J_p^T + lambda^2 I)^-1 (x_ref' + Kx e_x)
      qc  = qc + Ts qc'          (integrated joint command, starts at q(0))
      tau = Kd (qc' - q') + Kq (qc - q) + g_hat(q)

``x`` is the tool point (3-D position; ``J_p`` the top three rows of the geometric Jacobian
in the base frame). The simulator hands a controller the *joint* reference, so the
Cartesian reference is either the ``cartesian_reference`` given to the constructor (a
Trajectory with n = 3, evaluated on the controller's sample times when a run starts) or,
if none is given, the forward kinematics of the joint reference, ``x_ref = fk(q_ref)``,
``x_ref' = J_p(q_ref) q_ref'``, also computed once per run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from armbench.control.base import (
    Controller,
    Measurement,
    Reference,
    SimContext,
    check_model,
    check_n,
    gain_vector,
)
from armbench.motion.trajectory import Trajectory, to_joint_trajectory
from armbench.util.errors import ControlError, ValidationError
from armbench.util.jit import njit
from armbench.util.linalg import chol_solve, cholesky

__all__ = ["CartesianPD", "ResolvedRate", "ik_reference"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def ik_reference(
    robot: Any,
    cartesian: Trajectory,
    *,
    dt: float = 0.01,
    q0: Any = None,
    branch: str | None = None,
    max_step: float = 0.5,
    ik: Callable[[np.ndarray, np.ndarray | None], Any] | None = None,
) -> Trajectory:
    """Method I: the joint reference for a Cartesian point path (``cartesian``, n = 3),
    sampled every ``dt`` seconds and solved by ``robot.ik`` (``branch`` for arms with an
    analytic solution, the previous sample as the guess for the numerical one), as a
    cubic spline (:func:`armbench.motion.trajectory.to_joint_trajectory`). Any joint controller
    then tracks it. Raises UnreachableError at the first point outside the workspace."""
    check_model(robot, "robot")
    if not isinstance(cartesian, Trajectory) or cartesian.n != 3:
        raise ValidationError("cartesian", "must be a Trajectory of a 3-D point (n = 3)")
    if ik is None:

        def ik(p: np.ndarray, guess: np.ndarray | None) -> np.ndarray:
            return robot.ik(p, guess, branch=branch)

    return to_joint_trajectory(cartesian, ik, dt=dt, q0=q0, max_step=max_step)


@njit
def _jt_pd(J, x, p_ref, pd_ref, qd, Kp, Kd, Kq):
    """J_p^T (Kp (p_ref - x) + Kd (pd_ref - J_p qd)) - Kq qd, J_p = J[:3]."""
    n = qd.size
    f = np.empty(3)
    for i in range(3):
        v = 0.0
        for j in range(n):
            v += J[i, j] * qd[j]
        f[i] = Kp[i] * (p_ref[i] - x[i]) + Kd[i] * (pd_ref[i] - v)
    tau = np.empty(n)
    for j in range(n):
        tau[j] = J[0, j] * f[0] + J[1, j] * f[1] + J[2, j] * f[2] - Kq[j] * qd[j]
    return tau


@njit
def _resolved_rate(J, x, p_ref, pd_ref, q, qd, qc, Kx, Kd, Kq, lam2, Ts, use_pos):
    """qc' = J_p^T (J_p J_p^T + lam2 I)^-1 (pd_ref + Kx (p_ref - x)) by a 3x3 Cholesky;
    tau = Kd (qc' - qd) (+ Kq (qc - q), qc integrated in place). Returns (tau, ok)."""
    n = qd.size
    b = np.empty(3)
    for i in range(3):
        b[i] = pd_ref[i] + Kx[i] * (p_ref[i] - x[i])
    A = np.empty((3, 3))
    for i in range(3):
        for k in range(3):
            acc = 0.0
            for j in range(n):
                acc += J[i, j] * J[k, j]
            A[i, k] = acc + (lam2 if i == k else 0.0)
    L = np.zeros((3, 3))
    scale = max(A[0, 0], A[1, 1], A[2, 2], 1e-300)
    if not cholesky(A, L, 1e-13 * scale):
        return np.zeros(n), False
    yv = np.empty(3)
    chol_solve(L, b, yv)
    tau = np.empty(n)
    for j in range(n):
        qcd = J[0, j] * yv[0] + J[1, j] * yv[1] + J[2, j] * yv[2]
        tau[j] = Kd[j] * (qcd - qd[j])
        if use_pos:
            qc[j] += Ts * qcd
            tau[j] += Kq[j] * (qc[j] - q[j])
    return tau, True


def _cartesian_grid(
    model: Any, cart: Trajectory | None, ctx: SimContext
) -> tuple[np.ndarray, np.ndarray]:
    """x_ref, x_ref' on the run's sample grid (K, 3)."""
    if cart is not None:
        P, Pd, _ = cart.evaluate(ctx.t)
        return np.ascontiguousarray(P), np.ascontiguousarray(Pd)
    m = model.model
    d = m.createData()
    fid = m.getFrameId("tool")
    P = np.empty((ctx.t.size, 3))
    Pd = np.empty((ctx.t.size, 3))
    for k in range(ctx.t.size):
        J = pin.computeFrameJacobian(m, d, ctx.ref_q[k], fid, _LWA).reshape(6, -1)
        P[k] = d.oMf[fid].translation
        Pd[k] = J[:3] @ ctx.ref_qd[k]
    return P, Pd


def _check_cart(cart: Any) -> None:
    if cart is not None and (not isinstance(cart, Trajectory) or cart.n != 3):
        raise ValidationError(
            "cartesian_reference", "must be a Trajectory of the tool point (n = 3) or None"
        )


@dataclass
class CartesianState:
    """Run state of the Cartesian controllers: Pinocchio data, the Cartesian reference
    on the run's sample grid (positions ``P``, velocities ``Pd``, (K, 3)) and the
    integrated joint command ``qc`` (resolved rate)."""

    data: Any
    P: np.ndarray
    Pd: np.ndarray
    qc: np.ndarray


@dataclass(frozen=True, eq=False)
class CartesianPD(Controller):
    """Method II: ``tau = J_p^T (Kp e_x + Kd e_x') + g_hat(q) - Kq q'``.

    model: the controller's Robot. Kp > 0 [N/m], Kd >= 0 [N s/m]: per Cartesian axis
    (x, y, z) or scalar; Kq >= 0 [N m s/rad]: joint damping per joint (for the motion the
    tool point does not see). cartesian_reference: the tool-point Trajectory (n = 3), or
    None for ``fk(q_ref)``. gravity_compensation: add ``g_hat(q)``.
    """

    model: Any
    Kp: Any
    Kd: Any
    cartesian_reference: Any = None
    Kq: Any = 0.0
    gravity_compensation: bool = True

    name: ClassVar[str] = "cartesian-pd"

    def __post_init__(self) -> None:
        super().__post_init__()
        s = object.__setattr__
        m = check_model(self.model)
        s(self, "Kp", gain_vector(self.Kp, 3, "Kp"))
        s(self, "Kd", gain_vector(self.Kd, 3, "Kd", allow_zero=True))
        s(self, "Kq", gain_vector(self.Kq, m.n, "Kq", allow_zero=True))
        _check_cart(self.cartesian_reference)
        s(self, "_fid", m.model.getFrameId("tool"))

    def init_state(self, ctx: SimContext) -> CartesianState:
        check_n(ctx, self.model.n, "the controller's model")
        P, Pd = _cartesian_grid(self.model, self.cartesian_reference, ctx)
        return CartesianState(self.model.model.createData(), P, Pd, ctx.q0.copy())

    def step(self, state: CartesianState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        m, d = self.model.model, state.data
        q, qd = y.q, y.qd
        # also places the tool frame; (6, n) also for a 1-joint arm (Pinocchio: a vector)
        J = pin.computeFrameJacobian(m, d, q, self._fid, _LWA).reshape(6, -1)
        x = d.oMf[self._fid].translation
        k = r.k
        tau = _jt_pd(J, x, state.P[k], state.Pd[k], qd, self.Kp, self.Kd, self.Kq)
        if self.gravity_compensation:
            tau += pin.computeGeneralizedGravity(m, d, q)
        return tau


@dataclass(frozen=True, eq=False)
class ResolvedRate(Controller):
    """Method III: resolved-rate control through the damped inverse Jacobian.

    model: the controller's Robot. Kx > 0 [1/s]: Cartesian position gain per axis or
    scalar; damping >= 0 [m]: lambda of the damped least-squares inverse (0: the
    pseudo-inverse, singular at singularities); Kd > 0 [N m s/rad]: joint velocity
    servo gain (the velocity gain, named Kd as everywhere in armbench); Kq >= 0
    [N m/rad]: gain on the integrated joint command;
    cartesian_reference, gravity_compensation: as in CartesianPD.
    """

    model: Any
    Kx: Any
    Kd: Any
    cartesian_reference: Any = None
    damping: float = 1e-2
    Kq: Any = 0.0
    gravity_compensation: bool = True

    name: ClassVar[str] = "resolved-rate"

    def __post_init__(self) -> None:
        super().__post_init__()
        s = object.__setattr__
        m = check_model(self.model)
        s(self, "Kx", gain_vector(self.Kx, 3, "Kx"))
        s(self, "Kd", gain_vector(self.Kd, m.n, "Kd"))
        s(self, "Kq", gain_vector(self.Kq, m.n, "Kq", allow_zero=True))
        lam = float(self.damping)
        if not (np.isfinite(lam) and lam >= 0):
            raise ValidationError("damping", f"must be >= 0, got {self.damping!r}")
        s(self, "damping", lam)
        _check_cart(self.cartesian_reference)
        s(self, "_fid", m.model.getFrameId("tool"))
        s(self, "_lam2", lam * lam)
        s(self, "_pos", bool(np.any(self.Kq > 0)))

    def init_state(self, ctx: SimContext) -> CartesianState:
        check_n(ctx, self.model.n, "the controller's model")
        P, Pd = _cartesian_grid(self.model, self.cartesian_reference, ctx)
        return CartesianState(self.model.model.createData(), P, Pd, ctx.q0.copy())

    def step(self, state: CartesianState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        m, d = self.model.model, state.data
        q, qd = y.q, y.qd
        J = pin.computeFrameJacobian(m, d, q, self._fid, _LWA).reshape(6, -1)
        x = d.oMf[self._fid].translation
        k = r.k
        tau, ok = _resolved_rate(
            J, x, state.P[k], state.Pd[k], q, qd, state.qc, self.Kx, self.Kd, self.Kq,
            self._lam2, self.Ts, self._pos,
        )  # fmt: skip
        if not ok:
            raise ControlError("damping", f"J J^T is singular at q = {q.tolist()}; use damping > 0")
        if self.gravity_compensation:
            tau += pin.computeGeneralizedGravity(m, d, q)
        return tau
