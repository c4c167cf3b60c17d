"""Force and interaction control: the laws that push on the world.

Source: the textbook chapter "Robotics Unit 3: Control of manipulators" ("the textbook"), Sections
8.12-8.14, Eqs. (8.72)-(8.111), Example 8.5; the lecture "Introduction to Robotics, Lecture 10
(Technical Aspects of Multimodal Systems)" (hybrid
force/position control with two feedback loops). Conventions shared by every law here:

* Task space: the tool point's coordinates along the base ``axes`` (default the first n of
  x, y, z), x = fk(q), x' = J q', J the position Jacobian's rows for those axes
  (compiled: :func:`armbench.model.chain.tool_kinematics`). The position reference is the
  joint reference through the controller model's kinematics: x_d = fk(q_ref),
  x_d' = J(q_ref) q_ref', x_d'' ~ J(q_ref) q_ref'' (the J' q' term is dropped).
* Force: ``y.F`` is the wrist sensor's force of the environment on the tool; the laws
  control the force the tool applies *on the environment*, f = -F (per task axis, signed),
  so against a wall at x_e the textbook's f_e = k_e (x - x_e) (Eq. 8.73) holds with signs
  along any axis. The force set-point f_d is a :class:`ForceSetpoint` (steps in time,
  looked up from the sample time inside the kernel).
* Output: joint torques; G(q) is the controller model's gravity (compiled RNEA).
* Compiled: each law is a :class:`~armbench.control.kernel.KernelController`, one numba
  kernel of the signature ``kernel(p, m, k, t, Ts, y, F, ref, u)`` that reads the force
  from ``F`` and the joint reference from ``ref[0]``; the Python step and the loop's
  compiled path call the same kernel.

Names (one rule for every law here): ``Kp``, ``Ki``, ``Kd`` are the gains of a position
loop, joint or task space (the hybrid law's task-space loop, the impedance law's
task-space PD, the inner joint PD of the impedance schemes); the force loop's gains carry
the suffix ``_f`` and act the same way in every law: ``Kp_f`` on the force error, ``Ki_f``
on its integral, ``Kd_f`` on the force rate (measured, or k_e x' in its place); a target
impedance is ``mass``, ``damping``, ``stiffness``; ``ke`` is the environment stiffness a
law assumes. The names of armbench 0.2 (``Kpf``, ``Kif``, ``Kvf``; force-spring's ``Kp``,
``Kd``; ``M``, ``B``, ``K``, ``Kq``, ``Dq``; ``Kp0``, ``Kd0``) are refused with a
ValidationError that names the new one (:attr:`_TaskSpace.renamed`).

Laws:

:class:`ForceControl` ("force-spring", Eqs. 8.72-8.82): the mass against a spring along a
push direction d; f = m k_e^-1 [f_d'' + Kd_f e_f' + Kp_f e_f] + f_d (8.80) or, with the
force rate replaced by k_e x' (8.81), f = m [k_e^-1 Kp_f e_f - Kd_f x'] + f_d (8.82, the
default); tau = J^T d f + G. With 8.82 on the exact model the force obeys
f'' + Kd_f f' + (Kp_f + k_e/m) f = (Kp_f + k_e/m) f_d: a second-order step response with
wn^2 = Kp_f + k_e/m, 2 zeta wn = Kd_f and no steady-state error.

:class:`HybridForcePosition` ("hybrid-force-position", Raibert and Craig, Eq. 8.83): the
selection matrix C (1 on position-controlled axes) and C' = I - C split the task space
into a position loop and a force loop (the lecture's two feedback loops)::

    a_x = x_d'' + Kd (x_d' - x') + Kp (x_d - x)
    a_f = k_e^-1 (Kp_f e_f + Ki_f int e_f) - Kd_f x'
    tau = J^T [Lambda (C a_x + C' a_f) + C' f_d] + G(q),   Lambda = (J M^-1 J^T)^-1

(Lambda = diag(2 m, m) on the textbook's Cartesian arm, where this is its Fig. 8.21; the
force loop is force-spring's 8.82 with Lambda for m). Where J is square (as many task axes
as joints) J^T Lambda = M J^-1, so the kernel gets M(q) J^-1 a + G(q) from one RNEA with
q' = 0 instead of building M(q) and Lambda; either way the matrix it inverts (J J^T or
J M^-1 J^T) is regularised by 1e-12 of its trace, so a singular configuration gives a
large, finite command.

:class:`Impedance` ("impedance", Eq. 8.91, Example 8.5): tau = J^T (Kp E + Kd E') + G(q),
E = x_d - x. Against a wall along its normal the tool settles where Kp (x_d - x) = f_e:
f = k_eq (x_d - x_e), k_eq = Kp k_e / (Kp + k_e) (the form of Eq. 8.105).

:class:`PureImpedance` ("impedance-position", Eqs. 8.99-8.107, Fig. 8.25): an impedance
filter driven by the force error, m x_c'' + b x_c' + k (x_c - x_r) = e_f, e_f = f_d - f
(Eq. 8.99; m, b, k the fields ``mass``, ``damping``, ``stiffness``; x_r = x_d), gives the
command x_c of an inner position loop (inverse kinematics q_c = ik(x_c),
q_c' = J^+ x_c', then the joint PD tau = Kp (q_c - q) + Kd (q_c' - q') + G(q)). The filter
is integrated by semi-implicit Euler over one period, and the inner loop acts on the
previous sample's x_c. The force error obeys
m e_f'' + b e_f' + (k + k_e) e_f = m f_d'' + b f_d' + k f_d + k k_e (x_e - x_r)
+ k_e (m eps'' + b eps' + k eps) (Eqs. 8.102, 8.106) with eps = x_c - x the inner loop's
residual error, so in steady state (Eqs. 8.104-8.107)::

    e_ss = k_eq (f_d / k_e + x_e - x_r + eps),   k_eq = k k_e / (k + k_e)

:class:`AdaptiveImpedance` ("adaptive-impedance", Eqs. 8.108-8.111, Fig. 8.26): the same
filter on the contact force, m x_c'' + b x_c' + k (x_c - x_r) = -f (the impedance of the
adaptive scheme), with the reference generated from the force error (Eq. 8.108)
x_r = g(t) + Kp_f(t) e_f + Kd_f(t) e_f' along the force axis and PI adaptation (Seraji
and Colbaugh's direct adaptive force tracking, the scheme the textbook sketches: its law
is not printed) towards the reference model e_f'' + 2 zeta wn e_f' + wn^2 e_f = 0
(8.111)::

    q    = wp e_f + wv e_f'
    g    = g(0)    + a1 int q + a2 q
    Kp_f = Kp_f(0) + b1 int q e_f + b2 q e_f
    Kd_f = Kd_f(0) + c1 int q e_f' + c2 q e_f'

with e_f' replaced by -k_e x' (the textbook's alternative to differentiating a noisy
force, the unknown k_e absorbed in the gains: here its estimate). g(0) = x_e^ + f_d / k_e^
+ f_d / k puts the reference where the estimates say the force is f_d (a set-point step
df adds df / k_e^ + df / k to g); the integral drives e_f to zero when x_e and k_e are
wrong. The integrals are backward rectangles.

Where the textbook's pages are missing (8.92-8.96, 8.100-8.101 are lost in the extraction)
the equations above are rederived and match what survives of Eqs. 8.102-8.107.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple, Self

import numpy as np

from armbench.control import params
from armbench.control.base import SimContext, check_n
from armbench.control.kernel import KernelController, KernelState
from armbench.control.params import Gain, param
from armbench.model.chain import (
    MAX_JOINTS,
    RNEAWork,
    chain,
    gravity_a0,
    rnea,
    tool_kinematics,
    tool_offset,
)
from armbench.model.robot import Robot
from armbench.util.errors import ValidationError
from armbench.util.jit import njit
from armbench.util.linalg import chol_solve, cholesky

__all__ = [
    "AdaptiveImpedance",
    "ForceControl",
    "ForceSetpoint",
    "HybridForcePosition",
    "Impedance",
    "PureImpedance",
    "TaskParams",
    "TaskKin",
]


f8 = np.float64
RENAMED_IN = "armbench 0.3"

# --------------------------------------------------------------------------- set-points


@dataclass(frozen=True, eq=False)
class ForceSetpoint:
    """A force set-point in time: ``steps`` ((t0, f0), (t1, f1), ...), each f a number or
    one per task axis [N], held from its time on (f before the first time is zero)."""

    steps: tuple = ((0.0, 0.0),)

    def __post_init__(self) -> None:
        try:
            steps = tuple(
                (float(t), np.atleast_1d(np.asarray(f, dtype=float))) for t, f in self.steps
            )
        except (TypeError, ValueError):
            raise ValidationError(
                "f_d", f"must be steps ((t, f), ...), got {self.steps!r}"
            ) from None
        if not steps:
            raise ValidationError("f_d", "needs at least one step")
        times = [t for t, _ in steps]
        if any(not math.isfinite(t) for t in times) or times != sorted(times):
            raise ValidationError("f_d", f"step times must be finite and ascending, got {times}")
        for _, f in steps:
            if f.ndim != 1 or not np.all(np.isfinite(f)):
                raise ValidationError("f_d", f"forces must be finite numbers, got {f.tolist()}")
        object.__setattr__(self, "steps", tuple((t, tuple(f.tolist())) for t, f in steps))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ForceSetpoint) and self.steps == other.steps

    def __hash__(self) -> int:
        return hash(self.steps)

    @classmethod
    def of(cls, value: Any) -> ForceSetpoint:
        """A set-point from a ForceSetpoint, a constant (number or per-axis list), None
        (zero) or a mapping {"steps": [[t, f], ...]} (scenario files)."""
        if isinstance(value, ForceSetpoint):
            return value
        if value is None:
            return cls()
        if isinstance(value, dict):
            if set(value) != {"steps"}:
                raise ValidationError("f_d", f"a table must hold 'steps' only, got {sorted(value)}")
            return cls(tuple(tuple(s) for s in value["steps"]))
        return cls(((0.0, value),))

    def table(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """(times (s,), forces (s, m)) with each step broadcast to m task axes."""
        t = np.array([s[0] for s in self.steps])
        f = np.zeros((len(self.steps), m))
        for i, (_, v) in enumerate(self.steps):
            v = np.asarray(v)
            if v.size not in (1, m):
                raise ValidationError(
                    "f_d", f"must have 1 or {m} entries (task axes), got {v.size}"
                )
            f[i] = v
        return t, f

    def at(self, t: float, m: int = 1) -> np.ndarray:
        times, f = self.table(m)
        i = int(np.searchsorted(times, t + 1e-12, side="right")) - 1
        return f[i] if i >= 0 else np.zeros(m)


# --------------------------------------------------------------------------- kernel records


class TaskParams(NamedTuple):
    """What every task-space kernel reads: the controller model's chain records, tool
    point and gravity, the task axes, the force set-point table and the period."""

    chain: np.ndarray  # the model's chain records (armbench.model.chain.CHAIN)
    tool_p: np.ndarray  # (3,) the tool point in the last joint frame [m]
    a0: np.ndarray  # (6,) gravity as a base acceleration
    axes: np.ndarray  # (m,) int64, indices into x, y, z
    fd_t: np.ndarray  # (s + 1,) set-point step times [s]; row 0 at -inf
    fd_f: np.ndarray  # (s + 1, m_f) set-point forces [N]; row 0 zero (before the first step)
    Ts: float  # the controller period [s] (the integrals' step)


class TaskKin(NamedTuple):
    """Task kinematics of one configuration (scratch, written each sample)."""

    pos: np.ndarray  # (3,) the tool point [m]
    vel: np.ndarray  # (3,) its velocity J q' [m/s]
    Jac: np.ndarray  # (6, n): rows 0-2 the position Jacobian, 3-5 tool_kinematics' scratch
    x: np.ndarray  # (m,) task coordinates
    xd: np.ndarray  # (m,) their rates
    Jt: np.ndarray  # (m, n) the task Jacobian (the rows of Jac for the axes)

    @classmethod
    def alloc(cls, n: int, m: int) -> TaskKin:
        return cls(np.zeros(3), np.zeros(3), np.zeros((6, n)), np.zeros(m), np.zeros(m),
                   np.zeros((m, n)))  # fmt: skip


class MassWork(NamedTuple):
    """Scratch of M(q) and its Cholesky factor."""

    e: np.ndarray  # (n,)
    col: np.ndarray  # (n,)
    M: np.ndarray  # (n, n)
    LM: np.ndarray  # (n, n)

    @classmethod
    def alloc(cls, n: int) -> MassWork:
        return cls(np.zeros(n), np.zeros(n), np.zeros((n, n)), np.zeros((n, n)))


class IKWork(NamedTuple):
    """Scratch of the inner loop's inverse kinematics (:func:`_ik_track`)."""

    pos: np.ndarray  # (3,)
    vel: np.ndarray  # (3,)
    Jac: np.ndarray  # (6, n)
    A: np.ndarray  # (m, m) J J^T + damping
    L: np.ndarray  # (m, m) its Cholesky factor
    rhs: np.ndarray  # (m,)
    z: np.ndarray  # (m,)

    @classmethod
    def alloc(cls, n: int, m: int) -> IKWork:
        return cls(np.zeros(3), np.zeros(3), np.zeros((6, n)), np.zeros((m, m)),
                   np.zeros((m, m)), np.zeros(m), np.zeros(m))  # fmt: skip


class ForceSpringParams(NamedTuple):
    """Constants of :func:`force_spring_step`."""

    task: TaskParams
    d: np.ndarray  # (3,) the unit push direction
    ke: float  # [N/m]
    Kp_f: float  # [1/s^2]
    Kd_f: float  # [1/s]
    mass: float  # [kg]; 0: the model's inertia along d at each sample
    rate_from_velocity: bool  # Eq. 8.82 (f' ~ k_e x'); False: Eq. 8.80 (backward difference)


class ForceSpringMemory(NamedTuple):
    kin: TaskKin
    G: np.ndarray  # (n,) gravity torque
    f_prev: np.ndarray  # (1,) the previous sample's force along d (Eq. 8.80)
    started: np.ndarray  # (1,) bool: f_prev holds a sample
    mw: MassWork
    rw: RNEAWork


class HybridParams(NamedTuple):
    """Constants of :func:`hybrid_step` (per task axis)."""

    task: TaskParams
    C: np.ndarray  # selection: 1 position, 0 force
    Kp: np.ndarray  # [1/s^2]
    Kd: np.ndarray  # [1/s]
    Kp_f: np.ndarray  # [1/s^2]
    Ki_f: np.ndarray  # [1/s^3]
    Kd_f: np.ndarray  # [1/s]
    ke: float  # [N/m]


class HybridMemory(NamedTuple):
    kin: TaskKin  # measured
    ref: TaskKin  # of the reference
    G: np.ndarray  # (n,)
    int_ef: np.ndarray  # (m,) the force error's integral [N s] (force axes)
    a: np.ndarray  # (m,) the task acceleration C a_x + C' a_f
    z: np.ndarray  # (m,) Lambda a
    w: np.ndarray  # (n,) J^-1 a (square J)
    X: np.ndarray  # (m, n) (M^-1 J^T)^T
    A: np.ndarray  # (m, m) J M^-1 J^T
    LA: np.ndarray  # (m, m) its Cholesky factor
    mw: MassWork
    rw: RNEAWork


class ImpedanceParams(NamedTuple):
    """Constants of :func:`impedance_step` (per task axis)."""

    task: TaskParams
    Kp: np.ndarray  # [N/m]
    Kd: np.ndarray  # [N s/m]
    gravity: bool


class ImpedanceMemory(NamedTuple):
    kin: TaskKin
    ref: TaskKin
    G: np.ndarray
    rw: RNEAWork


class ImpedancePositionParams(NamedTuple):
    """Constants of :func:`impedance_position_step`: the target impedance per task axis,
    the inner joint PD per joint."""

    task: TaskParams
    mass: np.ndarray  # [kg]
    damping: np.ndarray  # [N s/m]
    stiffness: np.ndarray  # [N/m]
    Kp: np.ndarray  # (n,) [N m/rad or N/m]
    Kd: np.ndarray  # (n,) [N m s/rad or N s/m]
    ik_iterations: int


class ImpedancePositionMemory(NamedTuple):
    kin: TaskKin  # measured (the adaptive scheme's x')
    ref: TaskKin  # of the reference: x_r
    G: np.ndarray
    xc: np.ndarray  # (m,) the impedance filter's output x_c [m]
    xcd: np.ndarray  # (m,) x_c' [m/s]
    qc: np.ndarray  # (n,) the inner loop's command q_c = ik(x_c)
    qdc: np.ndarray  # (n,) q_c' = J^+ x_c'
    ik: IKWork
    rw: RNEAWork


class AdaptiveParams(NamedTuple):
    """Constants of :func:`adaptive_impedance_step`: the pure scheme's and the
    adaptation's (force axis a, estimates, g(0), Kp_f(0), Kd_f(0), weights, PI gains)."""

    imp: ImpedancePositionParams
    a: int  # the force axis (index into axes)
    ke_hat: float  # [N/m]
    fd0: float  # the first set-point step's force on that axis [N]
    g0: float  # [m]
    Kp_f0: float  # [m/N]
    Kd_f0: float  # [m s/N]
    wp: float
    wv: float
    a1: float
    a2: float
    b1: float
    b2: float
    c1: float
    c2: float


class AdaptiveMemory(NamedTuple):
    imp: ImpedancePositionMemory
    int_q: np.ndarray  # (1,) int q dt
    int_q_ef: np.ndarray  # (1,) int q e_f dt
    int_q_rate: np.ndarray  # (1,) int q e_f' dt


# --------------------------------------------------------------------------- compiled parts


@njit
def setpoint_row(tp, t):  # pragma: no cover - numba
    """The row of ``tp.fd_f`` in force at time t: the last step at or before t (1e-12 s
    of slack for sample times), row 0 (zero) before the first."""
    i = 0
    fd_t = tp.fd_t
    for s in range(1, fd_t.shape[0]):
        if fd_t[s] <= t + 1e-12:
            i = s
        else:
            break
    return i


@njit
def task_kinematics(tp, q, qd, kin):  # pragma: no cover - numba
    """x, x' and the task Jacobian of the controller's model at (q, qd) into ``kin``."""
    tool_kinematics(tp.chain, tp.tool_p, q, qd, kin.pos, kin.vel, kin.Jac)
    axes = tp.axes
    n = q.shape[0]
    for i in range(axes.shape[0]):
        a = axes[i]
        kin.x[i] = kin.pos[a]
        kin.xd[i] = kin.vel[a]
        for j in range(n):
            kin.Jt[i, j] = kin.Jac[a, j]


@njit
def _gravity(tp, rw, q, G):  # pragma: no cover - numba
    rnea(tp.chain, tp.a0, rw, q, rw.zero, rw.zero, 1.0, G)


@njit
def _mass_factor(tp, rw, mw, q):  # pragma: no cover - numba
    """M(q) of the controller's model column by column (RNEA with qd = 0, g off) and its
    Cholesky factor into ``mw.LM`` (NaN where M is not positive definite)."""
    n = q.shape[0]
    e, col, M = mw.e, mw.col, mw.M
    for j in range(n):
        for i in range(n):
            e[i] = 0.0
        e[j] = 1.0
        rnea(tp.chain, tp.a0, rw, q, rw.zero, e, 0.0, col)
        for i in range(n):
            M[i, j] = col[i]
    cholesky(M, mw.LM, 0.0)


@njit
def force_spring_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """Eqs. 8.80 / 8.82 along the push direction d (ForceControl)."""
    tp = p.task
    q = y.q
    kin = m.kin
    task_kinematics(tp, q, y.qd, kin)
    _gravity(tp, m.rw, q, m.G)
    n = q.shape[0]
    d, Jac, mw = p.d, kin.Jac, m.mw
    f = -(F[0] * d[0] + F[1] * d[1] + F[2] * d[2])
    fd = tp.fd_f[setpoint_row(tp, t), 0]
    ef = fd - f
    for j in range(n):  # J^T d
        mw.e[j] = Jac[0, j] * d[0] + Jac[1, j] * d[1] + Jac[2, j] * d[2]
    mass = p.mass
    if mass <= 0.0:  # the model's inertia along d: 1 / (d^T J M^-1 J^T d)
        _mass_factor(tp, m.rw, mw, q)
        for j in range(n):
            mw.e[j] = Jac[0, j] * d[0] + Jac[1, j] * d[1] + Jac[2, j] * d[2]
        chol_solve(mw.LM, mw.e, mw.col)
        mass = 1.0 / np.dot(mw.e, mw.col)
    if p.rate_from_velocity:  # 8.82: the force rate from k_e x'
        vn = kin.vel[0] * d[0] + kin.vel[1] * d[1] + kin.vel[2] * d[2]
        fc = mass * (p.Kp_f / p.ke * ef - p.Kd_f * vn) + fd
    else:  # 8.80 with f_d'' = 0: the rate from the force's backward difference
        rate = -(f - m.f_prev[0]) / tp.Ts if m.started[0] else 0.0
        fc = mass / p.ke * (p.Kd_f * rate + p.Kp_f * ef) + fd
    m.f_prev[0] = f
    m.started[0] = True
    for j in range(n):
        u[j] = fc * mw.e[j] + m.G[j]


@njit
def hybrid_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """Raibert-Craig hybrid position/force control (HybridForcePosition, Eq. 8.83)."""
    tp = p.task
    q = y.q
    r = ref[0]
    kin, kr = m.kin, m.ref
    task_kinematics(tp, q, y.qd, kin)
    task_kinematics(tp, r.q, r.qd, kr)
    rqdd = r.qdd
    n, nm = q.shape[0], tp.axes.shape[0]
    row = setpoint_row(tp, t)
    fd = tp.fd_f[row]
    v = m.a
    for i in range(nm):
        C = p.C[i]
        ef = fd[i] + F[tp.axes[i]]  # f_d - f, f = -F
        m.int_ef[i] += (1.0 - C) * ef * tp.Ts
        acc = 0.0
        for j in range(n):
            acc += kr.Jt[i, j] * rqdd[j]
        a_x = acc + p.Kd[i] * (kr.xd[i] - kin.xd[i]) + p.Kp[i] * (kr.x[i] - kin.x[i])
        a_f = (p.Kp_f[i] * ef + p.Ki_f[i] * m.int_ef[i]) / p.ke - p.Kd_f[i] * kin.xd[i]
        v[i] = C * a_x + (1.0 - C) * a_f
    Jt, A, LA, z = kin.Jt, m.A, m.LA, m.z
    if nm == n:
        # square J: J^T Lambda a = M J^-1 a, so one RNEA (q' = 0) gives M w + G(q) with
        # w = J^-1 a, solved as J^T (J J^T)^-1 a and regularised as below
        _gram(Jt, Jt, A)
        cholesky(A, LA, 0.0)
        chol_solve(LA, v, z)
        w = m.w
        for j in range(n):
            acc = 0.0
            for i in range(nm):
                acc += Jt[i, j] * z[i]
            w[j] = acc
        rnea(tp.chain, tp.a0, m.rw, q, m.rw.zero, w, 1.0, u)
        for j in range(n):
            acc = u[j]
            for i in range(nm):
                acc += Jt[i, j] * (1.0 - p.C[i]) * fd[i]
            u[j] = acc
        return
    # Lambda a = (J M^-1 J^T)^-1 a
    _gravity(tp, m.rw, q, m.G)
    mw = m.mw
    _mass_factor(tp, m.rw, mw, q)
    X = m.X
    for i in range(nm):  # X = (M^-1 J^T)^T row by row
        for j in range(n):
            mw.e[j] = Jt[i, j]
        chol_solve(mw.LM, mw.e, mw.col)
        for j in range(n):
            X[i, j] = mw.col[j]
    _gram(Jt, X, A)
    cholesky(A, LA, 0.0)
    chol_solve(LA, v, z)
    for j in range(n):
        acc = m.G[j]
        for i in range(nm):
            acc += Jt[i, j] * (z[i] + (1.0 - p.C[i]) * fd[i])
        u[j] = acc


@njit
def _gram(P, Q, A):  # pragma: no cover - numba
    """A = P Q^T + 1e-12 tr(P Q^T) I: the regularisation keeps A invertible at a
    singular configuration."""
    nm, n = P.shape
    tr = 0.0
    for a in range(nm):
        for b in range(nm):
            acc = 0.0
            for j in range(n):
                acc += P[a, j] * Q[b, j]
            A[a, b] = acc
        tr += A[a, a]
    for a in range(nm):
        A[a, a] += 1e-12 * tr


@njit
def impedance_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """tau = J^T (Kp E + Kd E') + G(q) (Impedance, Eq. 8.91)."""
    tp = p.task
    q = y.q
    r = ref[0]
    kin, kr = m.kin, m.ref
    task_kinematics(tp, q, y.qd, kin)
    task_kinematics(tp, r.q, r.qd, kr)
    n, nm = q.shape[0], tp.axes.shape[0]
    if p.gravity:
        _gravity(tp, m.rw, q, m.G)
    for j in range(n):
        acc = m.G[j] if p.gravity else 0.0
        for i in range(nm):
            w = p.Kp[i] * (kr.x[i] - kin.x[i]) + p.Kd[i] * (kr.xd[i] - kin.xd[i])
            acc += kin.Jt[i, j] * w
        u[j] = acc


@njit
def _ik_track(
    joints, tool_p, axes, x_c, xd_c, q_c, qd_c, pos, vel, Jac, iters, damping, A, L, rhs, z
):  # pragma: no cover - numba
    """q_c with fk(q_c) = x_c on the task axes, by damped Gauss-Newton from the previous
    q_c (a few iterations track a smooth x_c), and qd_c = J^+ xd_c (A, L, rhs, z: m x m
    and m scratch)."""
    n = q_c.shape[0]
    m = axes.shape[0]
    for it in range(iters + 1):
        tool_kinematics(joints, tool_p, q_c, qd_c, pos, vel, Jac)
        for a in range(m):
            for b in range(m):
                s = damping if a == b else 0.0
                for j in range(n):
                    s += Jac[axes[a], j] * Jac[axes[b], j]
                A[a, b] = s
        cholesky(A, L, 0.0)
        if it == iters:
            break
        for a in range(m):
            rhs[a] = x_c[a] - pos[axes[a]]
        chol_solve(L, rhs, z)
        for j in range(n):
            s = 0.0
            for a in range(m):
                s += Jac[axes[a], j] * z[a]
            q_c[j] += s
    for a in range(m):
        rhs[a] = xd_c[a]
    chol_solve(L, rhs, z)
    for j in range(n):
        s = 0.0
        for a in range(m):
            s += Jac[axes[a], j] * z[a]
        qd_c[j] = s


@njit
def _inner_loop(p, m, y, u):  # pragma: no cover - numba
    """The inner position loop on the previous sample's x_c: q_c = ik(x_c),
    q_c' = J^+ x_c', u = Kp (q_c - q) + Kd (q_c' - q') + G(q)."""
    tp, w = p.task, m.ik
    _ik_track(tp.chain, tp.tool_p, tp.axes, m.xc, m.xcd, m.qc, m.qdc, w.pos, w.vel, w.Jac,
              p.ik_iterations, 1e-9, w.A, w.L, w.rhs, w.z)  # fmt: skip
    q, qd = y.q, y.qd
    _gravity(tp, m.rw, q, m.G)
    for j in range(q.shape[0]):
        u[j] = p.Kp[j] * (m.qc[j] - q[j]) + p.Kd[j] * (m.qdc[j] - qd[j]) + m.G[j]


@njit
def _filter(p, m, i, drive, x_r):  # pragma: no cover - numba
    """One period of m x_c'' + b x_c' + k (x_c - x_r) = drive on task axis i
    (semi-implicit Euler)."""
    acc = (drive - p.damping[i] * m.xcd[i] - p.stiffness[i] * (m.xc[i] - x_r)) / p.mass[i]
    m.xcd[i] += p.task.Ts * acc
    m.xc[i] += p.task.Ts * m.xcd[i]


@njit
def impedance_position_step(p, m, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """The pure impedance scheme (PureImpedance, Eq. 8.99): the inner loop's command,
    then the filter driven by e_f = f_d - f towards x_r = fk(q_ref)."""
    tp = p.task
    r = ref[0]
    task_kinematics(tp, r.q, r.qd, m.ref)
    _inner_loop(p, m, y, u)
    fd = tp.fd_f[setpoint_row(tp, t)]
    for i in range(tp.axes.shape[0]):
        _filter(p, m, i, fd[i] + F[tp.axes[i]], m.ref.x[i])


@njit
def adaptive_impedance_step(p, s, k, t, Ts, y, F, ref, u):  # pragma: no cover - numba
    """The direct adaptive scheme (AdaptiveImpedance, Eqs. 8.108-8.111): the inner loop's
    command, the PI adaptation of x_r on the force axis, the filter driven by -f."""
    ip, m = p.imp, s.imp
    tp = ip.task
    r = ref[0]
    task_kinematics(tp, y.q, y.qd, m.kin)
    task_kinematics(tp, r.q, r.qd, m.ref)
    _inner_loop(ip, m, y, u)
    a = p.a
    fd = tp.fd_f[setpoint_row(tp, t), a]
    ef = fd + F[tp.axes[a]]
    rate = -p.ke_hat * m.kin.xd[a]  # e_f' ~ -k_e x' (f_d constant)
    qw = p.wp * ef + p.wv * rate
    s.int_q[0] += tp.Ts * qw
    s.int_q_ef[0] += tp.Ts * qw * ef
    s.int_q_rate[0] += tp.Ts * qw * rate
    step = fd - p.fd0  # set-point steps move the reference as the estimates say
    g = p.g0 + p.a1 * s.int_q[0] + p.a2 * qw + step / p.ke_hat + step / ip.stiffness[a]
    Kp_f = p.Kp_f0 + p.b1 * s.int_q_ef[0] + p.b2 * qw * ef
    Kd_f = p.Kd_f0 + p.c1 * s.int_q_rate[0] + p.c2 * qw * rate
    for i in range(tp.axes.shape[0]):
        x_r = g + Kp_f * ef + Kd_f * rate if i == a else m.ref.x[i]
        _filter(ip, m, i, F[tp.axes[i]], x_r)  # drive -f = F


# --------------------------------------------------------------------------- controllers


def _renames(**new: str) -> dict[str, str]:
    """old name -> the note a ValidationError gives for it (the scenario reader's too)."""
    return {old: f"renamed {name} in {RENAMED_IN}" for old, name in new.items()}


@dataclass(frozen=True, eq=False)
class _TaskSpace(KernelController):
    """Shared set-up: the controller model's chain records, tool point, gravity, the
    task ``axes`` (indices into x, y, z) and the force set-point ``f_d``.

    ``renamed`` (class attribute): the parameter names a law had before, each with the
    note that names its new one; given to the constructor or in a scenario file they are
    a ValidationError naming the old field."""

    model: Robot = params.model()
    f_d: ForceSetpoint | Gain | Mapping[str, Any] | None = param(
        None, kind="other", unit="N", optional=True, form="float, list or steps",
        text="force set-point (none: no force; steps in time: ForceSetpoint)",
    )  # fmt: skip
    axes: tuple[int, ...] | None = param(
        None, kind="other", optional=True, form="list of 0, 1, 2",
        text="the task axes of the tool point (none: the first n of x, y, z)",
    )  # fmt: skip

    renamed: ClassVar[Mapping[str, str]] = {}

    def __new__(cls, *args: Any, **kwargs: Any) -> Self:
        for old in kwargs:
            if old in cls.renamed:
                raise ValidationError(old, cls.renamed[old])
        return super().__new__(cls)

    def __post_init__(self) -> None:
        super().__post_init__()
        n = self.model.n
        if n > MAX_JOINTS:
            raise ValidationError("model", f"task-space laws support up to {MAX_JOINTS} joints")
        axes = tuple(range(min(n, 3))) if self.axes is None else tuple(self.axes)
        if not axes or len(set(axes)) != len(axes) or any(a not in (0, 1, 2) for a in axes):
            raise ValidationError(
                "axes", f"must be distinct indices among 0, 1, 2, got {self.axes!r}"
            )
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "f_d", ForceSetpoint.of(self.f_d))
        self.f_d.table(self._fd_size())  # sizes checked here
        object.__setattr__(self, "_joints", chain(self.model))
        object.__setattr__(self, "_tool_p", tool_offset(self.model))
        object.__setattr__(self, "_a0", gravity_a0(self.model))
        object.__setattr__(self, "_axes", np.array(axes, dtype=np.int64))
        self._per_axis()

    @property
    def m(self) -> int:
        """Task-space dimension."""
        return len(self.axes)  # type: ignore[arg-type]

    def _fd_size(self) -> int:
        return self.m

    def _per_axis(self) -> None:
        """Broadcast every per-task-axis field (declared ``per="axis"``, already checked
        and bounded by its spec) to the ``m`` axes."""
        m = self.m
        for name, s in params.specs(self).items():
            arr = getattr(self, name)
            if s.kind != "gain" or s.per != "axis" or arr is None:
                continue
            if arr.size not in (1, m):
                raise ValidationError(
                    name, f"must be a number or {m} numbers (task axes), got {arr.tolist()}"
                )
            arr = np.broadcast_to(arr, (m,)).copy()
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def _task(self, ctx: SimContext) -> TaskParams:
        """The shared kernel constants for a run of ``ctx`` (its joint count checked)."""
        check_n(ctx, self.model.n, type(self).__name__)
        times, values = self.f_d.table(self._fd_size())
        fd_t = np.concatenate(([-np.inf], times))
        fd_f = np.concatenate((np.zeros((1, values.shape[1])), values))
        d = self.__dict__  # the chain records etc., made once by __post_init__
        return TaskParams(
            d["_joints"], d["_tool_p"], d["_a0"], d["_axes"], fd_t, fd_f, float(self.Ts)
        )


# --------------------------------------------------------------------------- 8.72-8.82


@dataclass(frozen=True, eq=False)
class ForceControl(_TaskSpace):
    """Force control of a mass against a spring (textbook Eqs. 8.72-8.82; module doc).

    direction: the push direction d (unit, base frame), e.g. into a wall; ke: the
    environment stiffness the law assumes [N/m]; Kp_f [1/s^2], Kd_f [1/s]: the force
    loop's gains (on the force error and on the force rate); f_d: the force set-point
    along d [N]; mass: the mass m the law assumes [kg] (None: the model's inertia along d,
    1 / (d^T J M^-1 J^T d), at each sample); law: "8.82" (the force rate from k_e x',
    default) or "8.80" (from the measured force's backward difference, with f_d'' = 0)."""

    direction: Gain = param(
        (1.0, 0.0, 0.0), per="any", form="list of 3 floats",
        text="push direction d (base frame; normalised)",
    )  # fmt: skip
    ke: float = param(
        1e4, kind="number", unit="N/m", text="environment stiffness the law assumes",
        lo=0.0, strict=True,
    )  # fmt: skip
    Kp_f: float = param(
        100.0, kind="number", unit="1/s^2", text="force loop: gain on the force error", lo=0.0
    )
    Kd_f: float = param(
        20.0, kind="number", unit="1/s", text="force loop: gain on the force rate (via ke x')",
        lo=0.0,
    )  # fmt: skip
    mass: float | None = param(
        None, kind="number", unit="kg", optional=True, lo=0.0, strict=True,
        text="mass the law assumes (none: the model's inertia along d, each sample)",
    )  # fmt: skip
    law: str = param(
        "8.82", kind="choice", choices=("8.82", "8.80"),
        text="the force rate from k_e x' (8.82) or from the measured force (8.80)",
    )  # fmt: skip

    name: ClassVar[str] = "force-spring"
    summary: ClassVar[str] = (
        "Force control of the tool pushing on a spring-like environment (textbook)."
    )
    kernel: ClassVar[Any] = force_spring_step
    renamed: ClassVar[Mapping[str, str]] = _renames(Kp="Kp_f", Kd="Kd_f")

    def __post_init__(self) -> None:
        super().__post_init__()
        d = self.direction
        if d.shape != (3,) or np.linalg.norm(d) < 1e-9:
            raise ValidationError("direction", f"must be a non-zero 3-vector, got {d.tolist()}")
        d = d / np.linalg.norm(d)
        d.setflags(write=False)
        object.__setattr__(self, "direction", d)

    def _fd_size(self) -> int:
        return 1

    def kernel_init(self, ctx: SimContext) -> tuple[ForceSpringParams, ForceSpringMemory]:
        task = self._task(ctx)
        n = ctx.n
        p = ForceSpringParams(
            task=task, d=np.array(self.direction), ke=float(self.ke), Kp_f=float(self.Kp_f),
            Kd_f=float(self.Kd_f), mass=0.0 if self.mass is None else float(self.mass),
            rate_from_velocity=self.law == "8.82",
        )  # fmt: skip
        mem = ForceSpringMemory(
            TaskKin.alloc(n, self.m), np.zeros(n), np.zeros(1), np.zeros(1, np.bool_),
            MassWork.alloc(n), RNEAWork.alloc(n),
        )  # fmt: skip
        return p, mem


# --------------------------------------------------------------------------- 8.83


@dataclass(frozen=True, eq=False)
class HybridForcePosition(_TaskSpace):
    """Hybrid position/force control, Raibert and Craig (textbook Eq. 8.83; module doc).

    C: the diagonal of the selection matrix, 1 where the task axis is position-controlled,
    0 where force-controlled (C' = I - C); Kp [1/s^2], Kd [1/s]: the position loop;
    Kp_f [1/s^2], Ki_f [1/s^3] (on the force error's integral), Kd_f [1/s] (on x', the
    force rate over k_e): the force loop, with ke the environment stiffness the law assumes
    [N/m]; f_d: the force set-point per task axis (used on C' axes)."""

    C: Gain = param(
        (1.0, 0.0), per="axis", text="selection: 1 position-controlled, 0 force-controlled"
    )
    Kp: Gain = param(400.0, per="axis", unit="1/s^2", text="position loop: gain", lo=0.0)
    Kd: Gain = param(40.0, per="axis", unit="1/s", text="position loop: velocity gain", lo=0.0)
    Kp_f: Gain = param(
        100.0, per="axis", unit="1/s^2", text="force loop: gain on the force error", lo=0.0
    )
    Ki_f: Gain = param(
        0.0, per="axis", unit="1/s^3", text="force loop: gain on the force error's integral",
        lo=0.0,
    )  # fmt: skip
    Kd_f: Gain = param(
        20.0, per="axis", unit="1/s", text="force loop: gain on the force rate (via ke x')",
        lo=0.0,
    )  # fmt: skip
    ke: float = param(
        1e4, kind="number", unit="N/m", text="environment stiffness the law assumes",
        lo=0.0, strict=True,
    )  # fmt: skip

    name: ClassVar[str] = "hybrid-force-position"
    summary: ClassVar[str] = (
        "Hybrid position/force control: position on some task axes, force on the rest."
    )
    kernel: ClassVar[Any] = hybrid_step
    renamed: ClassVar[Mapping[str, str]] = _renames(Kpf="Kp_f", Kif="Ki_f", Kvf="Kd_f")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not np.all((self.C == 0) | (self.C == 1)):
            raise ValidationError("C", f"must be 0 or 1 per task axis, got {self.C.tolist()}")

    def kernel_init(self, ctx: SimContext) -> tuple[HybridParams, HybridMemory]:
        task = self._task(ctx)
        n, m = ctx.n, self.m
        p = HybridParams(
            task, C=np.array(self.C), Kp=np.array(self.Kp), Kd=np.array(self.Kd),
            Kp_f=np.array(self.Kp_f), Ki_f=np.array(self.Ki_f), Kd_f=np.array(self.Kd_f),
            ke=float(self.ke),
        )  # fmt: skip
        mem = HybridMemory(
            TaskKin.alloc(n, m), TaskKin.alloc(n, m), np.zeros(n), np.zeros(m), np.zeros(m),
            np.zeros(m), np.zeros(n), np.zeros((m, n)), np.zeros((m, m)), np.zeros((m, m)),
            MassWork.alloc(n), RNEAWork.alloc(n),
        )  # fmt: skip
        return p, mem

    def stats(self, state: KernelState) -> dict[str, Any]:
        return {"force_error_integral": state.memory.int_ef.tolist()}


# --------------------------------------------------------------------------- 8.91


@dataclass(frozen=True, eq=False)
class Impedance(_TaskSpace):
    """Impedance control, tau = J^T (Kp E + Kd E') + G(q) (textbook Eq. 8.91, Example
    8.5): the task-space PD Kp [N/m] and Kd [N s/m] per task axis, the stiffness and damping
    the environment sees; gravity: add the model's G(q) (Example 8.5 assumes no gravity
    loading)."""

    Kp: Gain = param(
        1000.0, per="axis", unit="N/m", text="task-space stiffness (what the wall sees)", lo=0.0
    )
    Kd: Gain = param(
        50.0, per="axis", unit="N s/m", text="task-space damping (what the wall sees)", lo=0.0
    )
    gravity: bool = param(True, kind="flag", text="add the model's gravity torque G(q)")

    name: ClassVar[str] = "impedance"
    summary: ClassVar[str] = (
        "Impedance control: the tool behaves as a spring and damper on the task axes."
    )
    kernel: ClassVar[Any] = impedance_step

    def kernel_init(self, ctx: SimContext) -> tuple[ImpedanceParams, ImpedanceMemory]:
        task = self._task(ctx)
        n, m = ctx.n, self.m
        p = ImpedanceParams(task, np.array(self.Kp), np.array(self.Kd), bool(self.gravity))
        mem = ImpedanceMemory(TaskKin.alloc(n, m), TaskKin.alloc(n, m), np.zeros(n),
                              RNEAWork.alloc(n))  # fmt: skip
        return p, mem


# --------------------------------------------------------------------------- 8.99-8.107


@dataclass(frozen=True, eq=False)
class PureImpedance(_TaskSpace):
    """The pure impedance scheme with an inner position loop (textbook Eqs. 8.99-8.107,
    Fig. 8.25; module doc).

    mass, damping, stiffness: the target impedance m, b, k per task axis [kg, N s/m,
    N/m]; f_d: the force set-point per task axis; Kp [N m/rad or N/m] and Kd [N m s/rad or
    N s/m]: the inner joint PD (with the model's gravity), per joint; ik_iterations:
    Gauss-Newton steps per sample for x_c -> q_c."""

    mass: Gain = param(
        1.0, per="axis", unit="kg", text="target impedance: inertia", lo=0.0, strict=True
    )
    damping: Gain = param(60.0, per="axis", unit="N s/m", text="target impedance: damping", lo=0.0)
    stiffness: Gain = param(
        1000.0, per="axis", unit="N/m", text="target impedance: stiffness", lo=0.0, strict=True
    )
    Kp: Gain = param(
        2e4, unit="N m/rad or N/m", text="inner joint position loop: position gain", lo=0.0
    )
    Kd: Gain = param(
        300.0, unit="N m s/rad or N s/m", text="inner joint position loop: velocity gain", lo=0.0
    )
    ik_iterations: int = param(
        2, kind="integer", text="Gauss-Newton steps per sample for the inner IK", lo=1.0
    )

    name: ClassVar[str] = "impedance-position"
    summary: ClassVar[str] = (
        "Impedance control through an inner joint position loop (the pure scheme)."
    )
    kernel: ClassVar[Any] = impedance_position_step
    renamed: ClassVar[Mapping[str, str]] = _renames(
        M="mass", B="damping", K="stiffness", Kq="Kp", Dq="Kd"
    )

    def __post_init__(self) -> None:
        super().__post_init__()

    def _impedance_init(
        self, ctx: SimContext
    ) -> tuple[ImpedancePositionParams, ImpedancePositionMemory]:
        task = self._task(ctx)
        n, m = ctx.n, self.m
        p = ImpedancePositionParams(
            task, np.array(self.mass), np.array(self.damping), np.array(self.stiffness),
            np.array(self.Kp), np.array(self.Kd), int(self.ik_iterations),
        )  # fmt: skip
        mem = ImpedancePositionMemory(
            TaskKin.alloc(n, m), TaskKin.alloc(n, m), np.zeros(n), np.zeros(m), np.zeros(m),
            np.zeros(n), np.zeros(n), IKWork.alloc(n, m), RNEAWork.alloc(n),
        )  # fmt: skip
        # the filter starts at rest where the tool is: x_c = fk(q0), q_c = q0
        q0 = np.array(ctx.q0, dtype=float)
        w = mem.ik
        tool_kinematics(task.chain, task.tool_p, q0, np.zeros(n), w.pos, w.vel, w.Jac)
        mem.xc[:] = w.pos[list(self.axes)]  # type: ignore[arg-type]
        mem.qc[:] = q0
        return p, mem

    def kernel_init(self, ctx: SimContext) -> tuple[Any, Any]:
        return self._impedance_init(ctx)

    @staticmethod
    def steady_state_error(
        f_d: float, k: float, ke: float, x_e: float, x_r: float, eps: float = 0.0
    ) -> float:
        """e_ss = k_eq (f_d / k_e + x_e - x_r + eps), k_eq = k k_e / (k + k_e) (Eqs.
        8.104-8.107), for a push along +x (signed coordinates)."""
        return k * ke / (k + ke) * (f_d / ke + x_e - x_r + eps)


# --------------------------------------------------------------------------- 8.108-8.111


@dataclass(frozen=True, eq=False)
class AdaptiveImpedance(PureImpedance):
    """Direct adaptive impedance control (textbook Eqs. 8.108-8.111, Fig. 8.26; module doc).

    force_axis: the task axis (index into ``axes``) whose force is tracked; xe_hat [m],
    ke_hat [N/m]: the environment's location along that axis and stiffness as the law
    believes them; wp, wv [s]: the weights of q = wp e_f + wv e_f'; a1, a2, b1, b2, c1, c2:
    the PI adaptation gains of g, Kp_f, Kd_f; Kp_f0 [m/N], Kd_f0 [m s/N]: the initial force
    gains (g(0) from the estimates)."""

    force_axis: int = param(0, kind="integer", text="the task axis whose force is tracked", lo=0.0)
    xe_hat: float = param(
        0.0, kind="number", unit="m", text="believed environment location on that axis"
    )
    ke_hat: float = param(
        1e4, kind="number", unit="N/m", text="believed environment stiffness", lo=0.0,
        strict=True,
    )  # fmt: skip
    wp: float = param(1.0, kind="number", text="weight of the force error in q")
    wv: float = param(0.0, kind="number", unit="s", text="weight of the force error rate in q")
    a1: float = param(1e-3, kind="number", text="PI adaptation of g: integral gain")
    a2: float = param(0.0, kind="number", text="PI adaptation of g: proportional gain")
    b1: float = param(0.0, kind="number", text="PI adaptation of Kp_f: integral gain")
    b2: float = param(0.0, kind="number", text="PI adaptation of Kp_f: proportional gain")
    c1: float = param(0.0, kind="number", text="PI adaptation of Kd_f: integral gain")
    c2: float = param(0.0, kind="number", text="PI adaptation of Kd_f: proportional gain")
    Kp_f0: float = param(
        0.0, kind="number", unit="m/N", text="initial force gain Kp_f(0) of the reference"
    )
    Kd_f0: float = param(
        0.0, kind="number", unit="m s/N", text="initial force-rate gain Kd_f(0) of the reference"
    )

    name: ClassVar[str] = "adaptive-impedance"
    summary: ClassVar[str] = (
        "Impedance control whose force gains adapt to an unknown environment (textbook)."
    )
    kernel: ClassVar[Any] = adaptive_impedance_step
    renamed: ClassVar[Mapping[str, str]] = {
        **PureImpedance.renamed,
        **_renames(Kp0="Kp_f0", Kd0="Kd_f0"),
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.force_axis >= self.m:
            raise ValidationError(
                "force_axis",
                f"must index the task axes 0..{self.m - 1}, got {self.force_axis!r}",
            )

    def kernel_init(self, ctx: SimContext) -> tuple[AdaptiveParams, AdaptiveMemory]:
        ip, im = self._impedance_init(ctx)
        a = self.force_axis
        fd0 = float(self.f_d.table(self.m)[1][0, a])
        g0 = self.xe_hat + fd0 / self.ke_hat + fd0 / float(self.stiffness[a])
        f = float
        p = AdaptiveParams(
            ip, a=a, ke_hat=f(self.ke_hat), fd0=fd0, g0=f(g0), Kp_f0=f(self.Kp_f0),
            Kd_f0=f(self.Kd_f0), wp=f(self.wp), wv=f(self.wv), a1=f(self.a1), a2=f(self.a2),
            b1=f(self.b1), b2=f(self.b2), c1=f(self.c1), c2=f(self.c2),
        )  # fmt: skip
        return p, AdaptiveMemory(im, np.zeros(1), np.zeros(1), np.zeros(1))

    def stats(self, state: KernelState) -> dict[str, Any]:
        p, s = state.params, state.memory
        return {
            "g": float(p.g0 + p.a1 * s.int_q[0]),
            "Kp_f": float(p.Kp_f0 + p.b1 * s.int_q_ef[0]),
            "Kd_f": float(p.Kd_f0 + p.c1 * s.int_q_rate[0]),
        }
