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

Both laws are compiled kernels (:func:`cartesian_pd_step`, :func:`resolved_rate_step`) over
the model's chain records: :func:`armbench.model.chain.tool_kinematics` gives ``x``,
``J_p q'`` and ``J_p``, :func:`armbench.model.chain.rnea` at rest ``g_hat(q)``
(``tests/test_cartesian.py`` checks the commands against the equations above written with
Pinocchio's kinematics and gravity). A singular ``J_p J_p^T + lambda^2 I`` makes the
resolved-rate kernel command NaN (the loop reports it with its time and joint) and its
Python ``step`` raise a ControlError naming ``damping``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from armbench.control import params
from armbench.control.base import (
    Measurement,
    Reference,
    SimContext,
    check_model,
    check_n,
)
from armbench.control.kernel import KernelController, KernelState
from armbench.control.params import Gain, param
from armbench.model.chain import RNEAWork, chain, gravity_a0, rnea, tool_kinematics, tool_offset
from armbench.model.robot import Robot
from armbench.motion.trajectory import Trajectory, to_joint_trajectory
from armbench.util.errors import ControlError, ValidationError
from armbench.util.jit import njit
from armbench.util.linalg import chol_solve, cholesky

__all__ = [
    "CartesianPD",
    "CartesianPDParams",
    "CartesianMemory",
    "ResolvedRate",
    "ResolvedRateParams",
    "ResolvedRateMemory",
    "cartesian_pd_step",
    "ik_reference",
    "resolved_rate_step",
]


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
def _tool_path(joints, tool_p, Q, QD, P, Pd, Jac):  # pragma: no cover - numba
    """fk(q_ref) and J_p(q_ref) q_ref' on the run's grid into P, Pd (K, 3)."""
    for k in range(P.shape[0]):
        tool_kinematics(joints, tool_p, Q[k], QD[k], P[k], Pd[k], Jac)


def _cartesian_grid(
    model: Any, cart: Trajectory | None, ctx: SimContext
) -> tuple[np.ndarray, np.ndarray]:
    """x_ref, x_ref' on the run's sample grid (K, 3), read-only."""
    if cart is not None:
        P, Pd, _ = cart.evaluate(ctx.t)
        P, Pd = np.array(P, dtype=float), np.array(Pd, dtype=float)
    else:
        K = ctx.t.size
        P, Pd = np.empty((K, 3)), np.empty((K, 3))
        # the joint reference carries preview rows past the grid: only the grid's K
        Q = np.ascontiguousarray(ctx.ref_q[:K], dtype=float)
        QD = np.ascontiguousarray(ctx.ref_qd[:K], dtype=float)
        _tool_path(chain(model), tool_offset(model), Q, QD, P, Pd, np.zeros((6, model.n)))
    P.setflags(write=False)
    Pd.setflags(write=False)
    return P, Pd


def _check_cart(cart: Any) -> None:
    if cart is not None and (not isinstance(cart, Trajectory) or cart.n != 3):
        raise ValidationError(
            "cartesian_reference", "must be a Trajectory of the tool point (n = 3) or None"
        )


def _xyz(law: Any) -> None:
    """Broadcast every per-axis gain of ``law`` (declared ``per="axis"``, already checked
    by its spec) to the three axes x, y, z."""
    for name, s in params.specs(law).items():
        v = getattr(law, name)
        if s.kind != "gain" or s.per != "axis" or v.size == 3:
            continue
        if v.size != 1:
            raise ValidationError(
                name, f"must be a number or 3 numbers (x, y, z), got {v.tolist()}"
            )
        v = np.full(3, float(v[0]))
        v.setflags(write=False)
        object.__setattr__(law, name, v)


class CartesianPDParams(NamedTuple):
    """Per-run constants of :func:`cartesian_pd_step`."""

    Kp: np.ndarray  # (3,) [N/m]
    Kd: np.ndarray  # (3,) [N s/m]
    Kq: np.ndarray  # (n,) [N m s/rad]
    gravity: bool  # add g_hat(q)
    chain: np.ndarray  # the model's chain records (armbench.model.chain.CHAIN)
    a0: np.ndarray  # gravity as a base acceleration
    tool_p: np.ndarray  # the tool point in the last joint's frame
    P: np.ndarray  # (K, 3) x_ref on the run's grid
    Pd: np.ndarray  # (K, 3) x_ref'


class CartesianMemory(NamedTuple):
    """Scratch of the Cartesian kernels: the tool point, its velocity, the Jacobian
    (rows 0-2; 3-5 scratch of tool_kinematics), the gravity torque and its RNEA work."""

    x: np.ndarray  # (3,)
    v: np.ndarray  # (3,) J_p q'
    J: np.ndarray  # (6, n)
    g: np.ndarray  # (n,)
    work: RNEAWork

    @classmethod
    def alloc(cls, n: int) -> CartesianMemory:
        return cls(np.zeros(3), np.zeros(3), np.zeros((6, n)), np.zeros(n), RNEAWork.alloc(n))


@njit
def _gravity(p, g, work, q, u):  # pragma: no cover - numba
    """u += g_hat(q) where the law compensates gravity."""
    if p.gravity:
        rnea(p.chain, p.a0, work, q, work.zero, work.zero, 1.0, g)
        for j in range(u.size):
            u[j] += g[j]


@njit
def cartesian_pd_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """tau = J_p^T (Kp (x_ref - x) + Kd (x_ref' - J_p q')) - Kq q' (+ g_hat(q))."""
    q, qd = y.q, y.qd
    x, v, J = m.x, m.v, m.J
    tool_kinematics(p.chain, p.tool_p, q, qd, x, v, J)
    kk = min(k, p.P.shape[0] - 1)
    P, Pd = p.P[kk], p.Pd[kk]
    f0 = p.Kp[0] * (P[0] - x[0]) + p.Kd[0] * (Pd[0] - v[0])
    f1 = p.Kp[1] * (P[1] - x[1]) + p.Kd[1] * (Pd[1] - v[1])
    f2 = p.Kp[2] * (P[2] - x[2]) + p.Kd[2] * (Pd[2] - v[2])
    for j in range(u.size):
        u[j] = J[0, j] * f0 + J[1, j] * f1 + J[2, j] * f2 - p.Kq[j] * qd[j]
    _gravity(p, m.g, m.work, q, u)


@dataclass(frozen=True, eq=False)
class CartesianPD(KernelController):
    """Method II: ``tau = J_p^T (Kp e_x + Kd e_x') + g_hat(q) - Kq q'``.

    model: the controller's Robot. Kp > 0 [N/m], Kd >= 0 [N s/m]: per Cartesian axis
    (x, y, z) or scalar; Kq >= 0 [N m s/rad]: joint damping per joint (for the motion the
    tool point does not see). cartesian_reference: the tool-point Trajectory (n = 3), or
    None for ``fk(q_ref)``. gravity_compensation: add ``g_hat(q)``.
    """

    model: Robot = params.model()
    Kp: Gain = param(
        per="axis", unit="N/m", text="Cartesian stiffness (per axis x, y, z)", lo=0.0,
        strict=True,
    )  # fmt: skip
    Kd: Gain = param(per="axis", unit="N s/m", text="Cartesian damping (per axis x, y, z)", lo=0.0)
    cartesian_reference: Trajectory | None = param(
        None, kind="other", unit="m", optional=True, form="Trajectory (n = 3)",
        text="tool-point path (none: fk of the joint reference)",
    )  # fmt: skip
    Kq: Gain = param(
        0.0, unit="N m s/rad", text="joint damping for the motion the tool does not see", lo=0.0
    )
    gravity_compensation: bool = param(
        True, kind="flag", text="add the model's gravity torque g(q)"
    )

    name: ClassVar[str] = "cartesian-pd"
    summary: ClassVar[str] = (
        "PD on the tool-point position through the Jacobian transpose, plus gravity."
    )
    kernel: ClassVar[Any] = cartesian_pd_step

    def __post_init__(self) -> None:
        super().__post_init__()
        _xyz(self)
        _check_cart(self.cartesian_reference)

    def kernel_init(self, ctx: SimContext) -> tuple[CartesianPDParams, CartesianMemory]:
        check_n(ctx, self.model.n, "the controller's model")
        P, Pd = _cartesian_grid(self.model, self.cartesian_reference, ctx)
        params = CartesianPDParams(
            Kp=np.array(self.Kp), Kd=np.array(self.Kd), Kq=np.array(self.Kq),
            gravity=bool(self.gravity_compensation), chain=chain(self.model),
            a0=gravity_a0(self.model), tool_p=tool_offset(self.model), P=P, Pd=Pd,
        )  # fmt: skip
        return params, CartesianMemory.alloc(self.model.n)


class ResolvedRateParams(NamedTuple):
    """Per-run constants of :func:`resolved_rate_step`."""

    Kx: np.ndarray  # (3,) [1/s]
    Kd: np.ndarray  # (n,) [N m s/rad]
    Kq: np.ndarray  # (n,) [N m/rad]
    lam2: float  # damping^2 [m^2]
    use_pos: bool  # any Kq > 0: integrate qc
    gravity: bool
    chain: np.ndarray
    a0: np.ndarray
    tool_p: np.ndarray
    P: np.ndarray  # (K, 3)
    Pd: np.ndarray  # (K, 3)


class ResolvedRateMemory(NamedTuple):
    """The integrated joint command, the failure flag of the sample, the kinematics and
    the 3 x 3 solve's scratch."""

    qc: np.ndarray  # (n,) integrated joint command, q(0) at the start
    singular: np.ndarray  # (1,) bool: J_p J_p^T + lambda^2 I was singular at this sample
    kin: CartesianMemory
    b: np.ndarray  # (3,) x_ref' + Kx e_x
    A: np.ndarray  # (3, 3) J_p J_p^T + lambda^2 I
    L: np.ndarray  # (3, 3) its Cholesky factor
    w: np.ndarray  # (3,) A^-1 b


@njit
def resolved_rate_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """qc' = J_p^T (J_p J_p^T + lambda^2 I)^-1 (x_ref' + Kx (x_ref - x)) by a 3 x 3
    Cholesky; tau = Kd (qc' - q') (+ Kq (qc - q), qc += Ts qc') (+ g_hat(q)). A singular
    solve sets ``m.singular`` and commands NaN."""
    q, qd = y.q, y.qd
    c = m.kin
    x, J = c.x, c.J
    tool_kinematics(p.chain, p.tool_p, q, qd, x, c.v, J)
    kk = min(k, p.P.shape[0] - 1)
    P, Pd = p.P[kk], p.Pd[kk]
    b, A, L = m.b, m.A, m.L
    n = u.size
    for i in range(3):
        b[i] = Pd[i] + p.Kx[i] * (P[i] - x[i])
    for i in range(3):
        for r in range(3):
            acc = 0.0
            for j in range(n):
                acc += J[i, j] * J[r, j]
            A[i, r] = acc + (p.lam2 if i == r else 0.0)
    scale = max(A[0, 0], A[1, 1], A[2, 2], 1e-300)
    ok = cholesky(A, L, 1e-13 * scale)
    m.singular[0] = not ok
    if not ok:
        for j in range(n):
            u[j] = np.nan
        return
    w = m.w
    chol_solve(L, b, w)
    for j in range(n):
        qcd = J[0, j] * w[0] + J[1, j] * w[1] + J[2, j] * w[2]
        u[j] = p.Kd[j] * (qcd - qd[j])
        if p.use_pos:
            m.qc[j] += Ts * qcd
            u[j] += p.Kq[j] * (m.qc[j] - q[j])
    _gravity(p, c.g, c.work, q, u)


@dataclass(frozen=True, eq=False)
class ResolvedRate(KernelController):
    """Method III: resolved-rate control through the damped inverse Jacobian.

    model: the controller's Robot. Kx > 0 [1/s]: Cartesian position gain per axis or
    scalar; damping >= 0 [m]: lambda of the damped least-squares inverse (0: the
    pseudo-inverse, singular at singularities); Kd > 0 [N m s/rad]: joint velocity
    servo gain (the velocity gain, named Kd as everywhere in armbench); Kq >= 0
    [N m/rad]: gain on the integrated joint command;
    cartesian_reference, gravity_compensation: as in CartesianPD. ``step`` raises a
    ControlError naming ``damping`` where ``J_p J_p^T + lambda^2 I`` is singular (the
    compiled run sees a NaN command).
    """

    model: Robot = params.model()
    Kx: Gain = param(
        per="axis", unit="1/s", text="Cartesian position gain (per axis x, y, z)", lo=0.0,
        strict=True,
    )  # fmt: skip
    Kd: Gain = param(unit="N m s/rad", text="joint velocity servo gain", lo=0.0, strict=True)
    cartesian_reference: Trajectory | None = param(
        None, kind="other", unit="m", optional=True, form="Trajectory (n = 3)",
        text="tool-point path (none: fk of the joint reference)",
    )  # fmt: skip
    damping: float = param(
        1e-2, kind="number", unit="m", lo=0.0,
        text="damped least-squares lambda (0: the pseudo-inverse, singular at singularities)",
    )  # fmt: skip
    Kq: Gain = param(0.0, unit="N m/rad", text="gain on the integrated joint command", lo=0.0)
    gravity_compensation: bool = param(
        True, kind="flag", text="add the model's gravity torque g(q)"
    )

    name: ClassVar[str] = "resolved-rate"
    summary: ClassVar[str] = (
        "Resolved-rate control: tool velocity through the damped inverse Jacobian."
    )
    kernel: ClassVar[Any] = resolved_rate_step

    def __post_init__(self) -> None:
        super().__post_init__()
        _xyz(self)
        _check_cart(self.cartesian_reference)

    def kernel_init(self, ctx: SimContext) -> tuple[ResolvedRateParams, ResolvedRateMemory]:
        check_n(ctx, self.model.n, "the controller's model")
        n = self.model.n
        P, Pd = _cartesian_grid(self.model, self.cartesian_reference, ctx)
        params = ResolvedRateParams(
            Kx=np.array(self.Kx), Kd=np.array(self.Kd), Kq=np.array(self.Kq),
            lam2=self.damping * self.damping, use_pos=bool(np.any(self.Kq > 0)),
            gravity=bool(self.gravity_compensation), chain=chain(self.model),
            a0=gravity_a0(self.model), tool_p=tool_offset(self.model), P=P, Pd=Pd,
        )  # fmt: skip
        memory = ResolvedRateMemory(
            qc=np.array(ctx.q0, dtype=float), singular=np.zeros(1, np.bool_),
            kin=CartesianMemory.alloc(n), b=np.zeros(3), A=np.zeros((3, 3)),
            L=np.zeros((3, 3)), w=np.zeros(3),
        )  # fmt: skip
        return params, memory

    def step(self, state: KernelState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        u = super().step(state, t, y, r)
        if state.memory.singular[0]:
            q = np.asarray(y.q, dtype=float).tolist()
            raise ControlError("damping", f"J J^T is singular at q = {q}; use damping > 0")
        return u
