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
  along any axis. The force set-point f_d is a :class:`ForceSetpoint` (steps in time).
* Output: joint torques; G(q) is the controller model's gravity (compiled RNEA).

Laws:

:class:`ForceControl` ("force-spring", Eqs. 8.72-8.82): the mass against a spring along a
push direction d; f = m k_e^-1 [f_d'' + Kd e_f' + Kp e_f] + f_d (8.80) or, with the force
rate replaced by k_e x' (8.81), f = m [k_e^-1 Kp e_f - Kd x'] + f_d (8.82, the default);
tau = J^T d f + G. With 8.82 on the exact model the force obeys
f'' + Kd f' + (Kp + k_e/m) f = (Kp + k_e/m) f_d: a second-order step response with
wn^2 = Kp + k_e/m, 2 zeta wn = Kd and no steady-state error.

:class:`HybridForcePosition` ("hybrid-force-position", Raibert and Craig, Eq. 8.83): the
selection matrix C (1 on position-controlled axes) and C' = I - C split the task space
into a position loop and a force loop (the lecture's two feedback loops)::

    a_x = x_d'' + Kd (x_d' - x') + Kp (x_d - x)
    a_f = k_e^-1 (Kpf e_f + Kif int e_f) - Kvf x'
    tau = J^T [Lambda (C a_x + C' a_f) + C' f_d] + G(q),   Lambda = (J M^-1 J^T)^-1

(Lambda = diag(2 m, m) on the textbook's Cartesian arm, where this is its Fig. 8.21).

:class:`Impedance` ("impedance", Eq. 8.91, Example 8.5): tau = J^T (Kp E + Kd E') + G(q),
E = x_d - x. Against a wall along its normal the tool settles where Kp (x_d - x) = f_e:
f = k_eq (x_d - x_e), k_eq = Kp k_e / (Kp + k_e) (the form of Eq. 8.105).

:class:`PureImpedance` ("impedance-position", Eqs. 8.99-8.107, Fig. 8.25): an impedance
filter driven by the force error, m x_c'' + b x_c' + k (x_c - x_r) = e_f, e_f = f_d - f
(Eq. 8.99), gives the command x_c of an inner position loop (inverse kinematics, joint PD
with gravity compensation). The force error obeys
m e_f'' + b e_f' + (k + k_e) e_f = m f_d'' + b f_d' + k f_d + k k_e (x_e - x_r)
+ k_e (m eps'' + b eps' + k eps) (Eqs. 8.102, 8.106) with eps = x_c - x the inner loop's
residual error, so in steady state (Eqs. 8.104-8.107)::

    e_ss = k_eq (f_d / k_e + x_e - x_r + eps),   k_eq = k k_e / (k + k_e)

:class:`AdaptiveImpedance` ("adaptive-impedance", Eqs. 8.108-8.111, Fig. 8.26): the same
filter on the contact force, m x_c'' + b x_c' + k (x_c - x_r) = -f (the impedance of the
adaptive scheme), with the reference generated from the force error (Eq. 8.108)
x_r = g(t) + Kp(t) e_f + Kd(t) e_f' along the force axis and PI adaptation (Seraji and
Colbaugh's direct adaptive force tracking, the scheme the textbook sketches: its law is
not printed) towards the reference model e_f'' + 2 zeta wn e_f' + wn^2 e_f = 0 (8.111)::

    q = wp e_f + wv e_f'
    g  = g(0)  + a1 int q + a2 q
    Kp = Kp(0) + b1 int q e_f + b2 q e_f
    Kd = Kd(0) + c1 int q e_f' + c2 q e_f'

with e_f' replaced by -k_e x' (the textbook's alternative to differentiating a noisy
force, the unknown k_e absorbed in the gains: here its estimate). g(0) = x_e^ + f_d / k_e^
+ f_d / k puts the reference where the estimates say the force is f_d; the integral
drives e_f to zero when x_e and k_e are wrong.

Where the textbook's pages are missing (8.92-8.96, 8.100-8.101 are lost in the extraction)
the equations above are rederived and match what survives of Eqs. 8.102-8.107.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from armbench.control.base import (
    Controller,
    Measurement,
    Reference,
    SimContext,
    check_model,
    check_n,
)
from armbench.model.chain import (
    MAX_JOINTS,
    RNEAWork,
    chain,
    gravity_a0,
    rnea,
    tool_kinematics,
    tool_offset,
)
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
]


f8 = np.float64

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


# --------------------------------------------------------------------------- kinematics
# --------------------------------------------------------------------------- workspace


def _workspace(n: int, m: int) -> np.ndarray:
    """One record holding a run's scratch, memory and gains (the compiled cores read it by
    field name): measured and reference kinematics, M(q), the force integral, the impedance
    filter and inner-loop command, the adaptive terms, the gains."""
    v, vn, vm = (f8, 3), (f8, n), (f8, m)
    dt = np.dtype(
        [("pos", *v), ("vel", *v), ("Jac", f8, (6, n)), ("G", *vn), ("x", *vm), ("xd", *vm),
         ("Jt", f8, (m, n)), ("posr", *v), ("velr", *v), ("Jacr", f8, (6, n)), ("Gr", *vn),
         ("xr", *vm), ("xdr", *vm), ("Jtr", f8, (m, n)), ("e", *vn), ("col", *vn),
         ("M", f8, (n, n)), ("int_ef", *vm), ("f_prev", *vm), ("xc", *vm), ("xcd", *vm),
         ("qc", *vn), ("qdc", *vn), ("ad", f8, 6),
         ("A", f8, (m, m)), ("LA", f8, (m, m)), ("rhs", *vm), ("z", *vm), ("LM", f8, (n, n)),
         ("X", f8, (m, n)), ("started", np.bool_),
         ("Ts", f8), ("ke", f8), ("mass", f8), ("law", np.int64), ("gravity", np.bool_),
         ("d", *v), ("C", *vm), ("Kp", *vm), ("Kd", *vm), ("Kpf", *vm), ("Kif", *vm),
         ("Kvf", *vm), ("Mi", *vm), ("Bi", *vm), ("Ki", *vm), ("Kq", *vn), ("Dq", *vn),
         ("iters", np.int64), ("fa", np.int64), ("ke_hat", f8), ("fd0", f8),
         ("wp", f8), ("wv", f8), ("a1", f8), ("a2", f8), ("b1", f8), ("b2", f8),
         ("c1", f8), ("c2", f8)]
    )  # fmt: skip
    return np.zeros(1, dt)


@njit
def _task_kinematics(joints, tool_p, a0, rw, q, qd, axes, pos, vel, Jac, G, x, xd, Jt):  # noqa: E501  # pragma: no cover - numba
    """Task coordinates x, rates xd, task Jacobian Jt (axes rows) and gravity torque G of
    the controller's model at (q, qd)."""
    tool_kinematics(joints, tool_p, q, qd, pos, vel, Jac)
    n = q.shape[0]
    for i in range(axes.shape[0]):
        a = axes[i]
        x[i] = pos[a]
        xd[i] = vel[a]
        for j in range(n):
            Jt[i, j] = Jac[a, j]
    rnea(joints, a0, rw, q, rw.zero, rw.zero, 1.0, G)


@njit
def _kin2(joints, tool_p, a0, rw, axes, w, q, qd, rq, rqd):  # pragma: no cover - numba
    """Measured and reference task kinematics into the workspace record w."""
    _task_kinematics(joints, tool_p, a0, rw, q, qd, axes, w.pos, w.vel, w.Jac, w.G, w.x, w.xd, w.Jt)  # noqa: E501
    _task_kinematics(
        joints, tool_p, a0, rw, rq, rqd, axes, w.posr, w.velr, w.Jacr, w.Gr, w.xr, w.xdr, w.Jtr
    )


@njit
def _mass_matrix(joints, a0, rw, q, e, col, M):  # pragma: no cover - numba
    """M(q) of the controller's model, column by column (RNEA with qd = 0, g off)."""
    n = q.shape[0]
    for j in range(n):
        for i in range(n):
            e[i] = 0.0
        e[j] = 1.0
        rnea(joints, a0, rw, q, rw.zero, e, 0.0, col)
        for i in range(n):
            M[i, j] = col[i]


@njit
def _force_spring_core(joints, tool_p, a0, rw, axes, ws, q, qd, rq, rqd, rqdd, F, fd, u):  # noqa: E501  # pragma: no cover - numba
    """Eqs. 8.80 / 8.82 along the push direction d (ForceControl)."""
    w = ws[0]
    _kin2(joints, tool_p, a0, rw, axes, w, q, qd, rq, rqd)
    n = q.shape[0]
    d = w.d
    f = -(F[0] * d[0] + F[1] * d[1] + F[2] * d[2])
    ef = fd[0] - f
    m = w.mass
    if m <= 0.0:  # the model's inertia along d
        _mass_matrix(joints, a0, rw, q, w.e, w.col, w.M)
        for j in range(n):
            w.e[j] = w.Jac[0, j] * d[0] + w.Jac[1, j] * d[1] + w.Jac[2, j] * d[2]
        cholesky(w.M, w.LM, 0.0)
        chol_solve(w.LM, w.e, w.col)
        m = 1.0 / np.dot(w.e, w.col)
    if w.law == 0:  # 8.82: the force rate from k_e x'
        vn = w.vel[0] * d[0] + w.vel[1] * d[1] + w.vel[2] * d[2]
        fc = m * (w.Kp[0] / w.ke * ef - w.Kd[0] * vn) + fd[0]
    else:  # 8.80 with f_d'' = 0: the rate from the force's backward difference
        rate = -(f - w.f_prev[0]) / w.Ts if w.started else 0.0
        fc = m / w.ke * (w.Kd[0] * rate + w.Kp[0] * ef) + fd[0]
    w.f_prev[0] = f
    w.started = True
    for j in range(n):
        u[j] = fc * (w.Jac[0, j] * d[0] + w.Jac[1, j] * d[1] + w.Jac[2, j] * d[2]) + w.G[j]


@njit
def _hybrid_core(joints, tool_p, a0, rw, axes, ws, q, qd, rq, rqd, rqdd, F, fd, u):  # noqa: E501  # pragma: no cover - numba
    """Raibert-Craig hybrid position/force control (HybridForcePosition, Eq. 8.83)."""
    w = ws[0]
    _kin2(joints, tool_p, a0, rw, axes, w, q, qd, rq, rqd)
    n, m = q.shape[0], axes.shape[0]
    v = w.rhs
    for i in range(m):
        C = w.C[i]
        ef = fd[i] + F[axes[i]]  # f_d - f, f = -F
        w.int_ef[i] += (1.0 - C) * ef * w.Ts
        acc = 0.0
        for j in range(n):
            acc += w.Jtr[i, j] * rqdd[j]
        a_x = acc + w.Kd[i] * (w.xdr[i] - w.xd[i]) + w.Kp[i] * (w.xr[i] - w.x[i])
        a_f = (w.Kpf[i] * ef + w.Kif[i] * w.int_ef[i]) / w.ke - w.Kvf[i] * w.xd[i]
        v[i] = C * a_x + (1.0 - C) * a_f
    # Lambda v = (J M^-1 J^T)^-1 v
    _mass_matrix(joints, a0, rw, q, w.e, w.col, w.M)
    cholesky(w.M, w.LM, 0.0)
    X, A = w.X, w.A
    for i in range(m):  # X = (M^-1 J^T)^T row by row
        for j in range(n):
            w.e[j] = w.Jt[i, j]
        chol_solve(w.LM, w.e, w.col)
        for j in range(n):
            X[i, j] = w.col[j]
    tr = 0.0
    for a in range(m):
        for b in range(m):
            acc = 0.0
            for j in range(n):
                acc += w.Jt[a, j] * X[b, j]
            A[a, b] = acc
        tr += A[a, a]
    for a in range(m):
        A[a, a] += 1e-12 * tr  # keeps A invertible at a singular configuration
    cholesky(A, w.LA, 0.0)
    z = w.z
    chol_solve(w.LA, v, z)
    for j in range(n):
        acc = w.G[j]
        for i in range(m):
            acc += w.Jt[i, j] * (z[i] + (1.0 - w.C[i]) * fd[i])
        u[j] = acc


@njit
def _impedance_core(joints, tool_p, a0, rw, axes, ws, q, qd, rq, rqd, rqdd, F, fd, u):  # noqa: E501  # pragma: no cover - numba
    """tau = J^T (Kp E + Kd E') + G(q) (Impedance, Eq. 8.91)."""
    w = ws[0]
    _kin2(joints, tool_p, a0, rw, axes, w, q, qd, rq, rqd)
    n, m = q.shape[0], axes.shape[0]
    for j in range(n):
        acc = w.G[j] if w.gravity else 0.0
        for i in range(m):
            acc += w.Jt[i, j] * (w.Kp[i] * (w.xr[i] - w.x[i]) + w.Kd[i] * (w.xdr[i] - w.xd[i]))
        u[j] = acc


@njit
def _ik_track(
    joints, tool_p, axes, x_c, xd_c, q_c, qd_c, pos, vel, Jac, iters, damping, A, L, rhs, z
):  # noqa: E501  # pragma: no cover - numba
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
def _impedance_position_core(joints, tool_p, a0, rw, axes, ws, q, qd, rq, rqd, rqdd, F, fd, u):  # noqa: E501  # pragma: no cover - numba
    """The pure impedance scheme (law 0, Eq. 8.99: the filter driven by e_f) and the direct
    adaptive one (law 1, Eqs. 8.108-8.111: driven by -f, x_r adapted on the force axis),
    both with the inner position loop (PureImpedance, AdaptiveImpedance)."""
    w = ws[0]
    _kin2(joints, tool_p, a0, rw, axes, w, q, qd, rq, rqd)
    n, m = q.shape[0], axes.shape[0]
    # inner loop on the command of the previous sample: x_c -> q_c -> joint PD + G(q)
    _ik_track(
        joints, tool_p, axes, w.xc, w.xcd, w.qc, w.qdc, w.posr, w.velr, w.Jacr, w.iters, 1e-9,
        w.A, w.LA, w.rhs, w.z,
    )  # fmt: skip
    for j in range(n):
        u[j] = w.Kq[j] * (w.qc[j] - q[j]) + w.Dq[j] * (w.qdc[j] - qd[j]) + w.G[j]
    if w.law == 1:
        a = w.fa
        ef = fd[a] + F[axes[a]]
        rate = -w.ke_hat * w.xd[a]  # e_f' ~ -k_e x' (f_d constant)
        ad = w.ad
        qw = w.wp * ef + w.wv * rate
        ad[3] += w.Ts * qw
        ad[4] += w.Ts * qw * ef
        ad[5] += w.Ts * qw * rate
        step = fd[a] - w.fd0  # set-point steps move the reference as the estimates say
        g = ad[0] + w.a1 * ad[3] + w.a2 * qw + step / w.ke_hat + step / w.Ki[a]
        Kp = ad[1] + w.b1 * ad[4] + w.b2 * qw * ef
        Kd = ad[2] + w.c1 * ad[5] + w.c2 * qw * rate
        w.xr[a] = g + Kp * ef + Kd * rate
    for i in range(m):
        f = -F[axes[i]]
        drive = -f if w.law == 1 else fd[i] - f
        acc = (drive - w.Bi[i] * w.xcd[i] - w.Ki[i] * (w.xc[i] - w.xr[i])) / w.Mi[i]
        w.xcd[i] += w.Ts * acc  # semi-implicit Euler over one period
        w.xc[i] += w.Ts * w.xcd[i]


# --------------------------------------------------------------------------- controllers


@dataclass(frozen=True, eq=False)
class _TaskSpace(Controller):
    """Shared set-up: the controller model's chain records, tool point, gravity, the
    task ``axes`` (indices into x, y, z) and the force set-point ``f_d``."""

    model: Any = None
    f_d: Any = None  # None: no force (a table {steps = ...} in scenario files)
    axes: tuple[int, ...] | None = None

    _core: ClassVar[Any] = None

    def __post_init__(self) -> None:
        super().__post_init__()
        check_model(self.model)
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

    @property
    def m(self) -> int:
        """Task-space dimension."""
        return len(self.axes)  # type: ignore[arg-type]

    def _fd_size(self) -> int:
        return self.m

    def _gains(self, value: Any, name: str, *, allow_zero: bool = True) -> np.ndarray:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        m = self.m
        if arr.ndim != 1 or arr.size not in (1, m):
            raise ValidationError(
                name, f"must be a number or {m} numbers (task axes), got {value!r}"
            )
        arr = np.broadcast_to(arr, (m,)).copy()
        bad = arr < 0 if allow_zero else arr <= 0
        if not np.all(np.isfinite(arr)) or np.any(bad):
            what = ">= 0" if allow_zero else "positive"
            raise ValidationError(name, f"must be finite and {what}, got {arr.tolist()}")
        arr.setflags(write=False)
        return arr

    def _fill(self, w: np.ndarray, ctx: SimContext) -> None:
        """Write the law's gains and initial memory into the workspace record."""
        w["Ts"] = self.Ts

    def init_state(self, ctx: SimContext) -> TaskState:
        check_n(ctx, self.model.n, type(self).__name__)
        n = ctx.n
        ws = _workspace(n, self.m)
        self._fill(ws, ctx)
        times, values = self.f_d.table(self._fd_size())
        return TaskState(ws, RNEAWork.alloc(n), times.tolist(), values)

    def step(self, state: TaskState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        i = bisect.bisect_right(state.fd_times, t + 1e-12) - 1
        fd = state.fd_values[i] if i >= 0 else state.fd_values[0] * 0.0
        u = np.empty(y.q.size)
        type(self)._core(
            self._joints, self._tool_p, self._a0, state.rw, self._axes, state.ws,
            np.ascontiguousarray(y.q, dtype=float), np.ascontiguousarray(y.qd, dtype=float),
            r.q, r.qd, r.qdd, np.ascontiguousarray(y.F, dtype=float), fd, u,
        )  # fmt: skip
        return u


@dataclass
class TaskState:
    """Run state of a task-space force law: ``ws``, one workspace record (kinematics
    scratch, force integral, impedance filter x_c, x_c', inner-loop command q_c, adaptive
    terms, gains), the RNEA scratch ``rw``, the set-point table."""

    ws: np.ndarray
    rw: RNEAWork
    fd_times: list
    fd_values: np.ndarray


# --------------------------------------------------------------------------- 8.72-8.82


@dataclass(frozen=True, eq=False)
class ForceControl(_TaskSpace):
    """Force control of a mass against a spring (textbook Eqs. 8.72-8.82; module doc).

    direction: the push direction d (unit, base frame), e.g. into a wall; ke: the
    environment stiffness the law assumes [N/m]; Kp [1/s^2], Kd [1/s]: the force loop's
    gains; f_d: the force set-point along d [N]; mass: the mass m the law assumes [kg]
    (None: the model's inertia along d, 1 / (d^T J M^-1 J^T d), at each sample);
    law: "8.82" (the force rate from k_e x', default) or "8.80" (from the measured force's
    backward difference, with f_d'' = 0)."""

    direction: Any = (1.0, 0.0, 0.0)
    ke: float = 1e4
    Kp: float = 100.0
    Kd: float = 20.0
    mass: float | None = None
    law: str = "8.82"

    name: ClassVar[str] = "force-spring"
    _core: ClassVar[Any] = _force_spring_core

    def __post_init__(self) -> None:
        super().__post_init__()
        d = np.asarray(self.direction, dtype=float).reshape(-1)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-9:
            raise ValidationError(
                "direction", f"must be a non-zero 3-vector, got {self.direction!r}"
            )
        d = d / np.linalg.norm(d)
        d.setflags(write=False)
        object.__setattr__(self, "direction", d)
        for f in ("ke", "Kp", "Kd"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v >= 0) or (f == "ke" and v == 0):
                what = "> 0" if f == "ke" else ">= 0"
                raise ValidationError(f, f"must be a finite number {what}, got {v!r}")
        if self.mass is not None and not (math.isfinite(self.mass) and self.mass > 0):
            raise ValidationError(
                "mass", f"must be a positive mass (kg) or None, got {self.mass!r}"
            )
        if self.law not in ("8.82", "8.80"):
            raise ValidationError("law", f"must be '8.82' or '8.80', got {self.law!r}")

    def _fd_size(self) -> int:
        return 1

    def _fill(self, w: np.ndarray, ctx: SimContext) -> None:
        super()._fill(w, ctx)
        w["d"], w["ke"] = self.direction, self.ke
        w["Kp"][0, 0], w["Kd"][0, 0] = self.Kp, self.Kd
        w["mass"] = 0.0 if self.mass is None else self.mass
        w["law"] = 0 if self.law == "8.82" else 1


# --------------------------------------------------------------------------- 8.83


@dataclass(frozen=True, eq=False)
class HybridForcePosition(_TaskSpace):
    """Hybrid position/force control, Raibert and Craig (textbook Eq. 8.83; module doc).

    C: the diagonal of the selection matrix, 1 where the task axis is position-controlled,
    0 where force-controlled (C' = I - C); Kp [1/s^2], Kd [1/s]: the position loop; Kpf,
    Kif [1/s] (integral), Kvf [1/s]: the force loop, with ke the environment stiffness
    the law assumes [N/m]; f_d: the force set-point per task axis (used on C' axes)."""

    C: Any = (1.0, 0.0)
    Kp: Any = 400.0
    Kd: Any = 40.0
    Kpf: Any = 100.0
    Kif: Any = 0.0
    Kvf: Any = 20.0
    ke: float = 1e4

    name: ClassVar[str] = "hybrid-force-position"
    _core: ClassVar[Any] = _hybrid_core

    def __post_init__(self) -> None:
        super().__post_init__()
        C = np.atleast_1d(np.asarray(self.C, dtype=float))
        if C.size == 1:
            C = np.full(self.m, C[0])
        if C.shape != (self.m,) or not np.all((C == 0) | (C == 1)):
            raise ValidationError(
                "C", f"must be {self.m} entries of 0 or 1 (task axes), got {self.C!r}"
            )
        C.setflags(write=False)
        object.__setattr__(self, "C", C)
        for f in ("Kp", "Kd", "Kpf", "Kif", "Kvf"):
            object.__setattr__(self, f, self._gains(getattr(self, f), f))
        if not (math.isfinite(self.ke) and self.ke > 0):
            raise ValidationError("ke", f"must be a positive stiffness (N/m), got {self.ke!r}")

    def _fill(self, w: np.ndarray, ctx: SimContext) -> None:
        super()._fill(w, ctx)
        w["ke"] = self.ke
        for f in ("C", "Kp", "Kd", "Kpf", "Kif", "Kvf"):
            w[f] = getattr(self, f)

    def stats(self, state: TaskState) -> dict[str, Any]:
        return {"force_error_integral": state.ws["int_ef"][0].tolist()}


# --------------------------------------------------------------------------- 8.91


@dataclass(frozen=True, eq=False)
class Impedance(_TaskSpace):
    """Impedance control, tau = J^T (Kp E + Kd E') + G(q) (textbook Eq. 8.91, Example
    8.5): Kp [N/m] and Kd [N s/m] per task axis, the stiffness and damping the environment
    sees; gravity: add the model's G(q) (Example 8.5 assumes no gravity loading)."""

    Kp: Any = 1000.0
    Kd: Any = 50.0
    gravity: bool = True

    name: ClassVar[str] = "impedance"
    _core: ClassVar[Any] = _impedance_core

    def __post_init__(self) -> None:
        super().__post_init__()
        for f in ("Kp", "Kd"):
            object.__setattr__(self, f, self._gains(getattr(self, f), f))

    def _fill(self, w: np.ndarray, ctx: SimContext) -> None:
        super()._fill(w, ctx)
        w["Kp"], w["Kd"], w["gravity"] = self.Kp, self.Kd, bool(self.gravity)


# --------------------------------------------------------------------------- 8.99-8.107


@dataclass(frozen=True, eq=False)
class PureImpedance(_TaskSpace):
    """The pure impedance scheme with an inner position loop (textbook Eqs. 8.99-8.107,
    Fig. 8.25; module doc).

    M, B, K: the target impedance per task axis [kg, N s/m, N/m]; f_d: the force set-point
    per task axis; Kq [N m/rad or N/m] and Dq: the inner joint PD (with the model's
    gravity); ik_iterations: Gauss-Newton steps per sample for x_c -> q_c."""

    M: Any = 1.0
    B: Any = 60.0
    K: Any = 1000.0
    Kq: Any = 2e4
    Dq: Any = 300.0
    ik_iterations: int = 2

    name: ClassVar[str] = "impedance-position"
    _core: ClassVar[Any] = _impedance_position_core

    def __post_init__(self) -> None:
        super().__post_init__()
        for f in ("M", "K"):
            object.__setattr__(self, f, self._gains(getattr(self, f), f, allow_zero=False))
        object.__setattr__(self, "B", self._gains(self.B, "B"))
        n = self.model.n
        for f in ("Kq", "Dq"):
            arr = np.atleast_1d(np.asarray(getattr(self, f), dtype=float))
            if arr.size not in (1, n) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
                raise ValidationError(
                    f, f"must be a number or {n} numbers >= 0, got {getattr(self, f)!r}"
                )
            arr = np.broadcast_to(arr, (n,)).copy()
            arr.setflags(write=False)
            object.__setattr__(self, f, arr)
        if not (isinstance(self.ik_iterations, int) and self.ik_iterations >= 1):
            raise ValidationError(
                "ik_iterations", f"must be an integer >= 1, got {self.ik_iterations!r}"
            )

    def _fill(self, w: np.ndarray, ctx: SimContext) -> None:
        super()._fill(w, ctx)
        w["Mi"], w["Bi"], w["Ki"] = self.M, self.B, self.K
        w["Kq"], w["Dq"], w["iters"] = self.Kq, self.Dq, self.ik_iterations
        q0 = np.asarray(ctx.q0, float)
        tool_kinematics(self._joints, self._tool_p, q0, np.zeros(ctx.n), w["posr"][0],
                        w["velr"][0], w["Jacr"][0])  # fmt: skip
        w["xc"] = w["posr"][0][list(self.axes)]  # type: ignore[arg-type]
        w["qc"] = q0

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

    force_axis: the task axis (index into ``axes``) whose force is tracked; xe_hat, ke_hat:
    the environment's location along that axis and stiffness as the law believes them;
    wp, wv: the weights of q = wp e_f + wv e_f'; a1, a2, b1, b2, c1, c2: the PI adaptation
    gains of g, Kp, Kd; Kp0, Kd0: their initial values (g(0) from the estimates)."""

    force_axis: int = 0
    xe_hat: float = 0.0
    ke_hat: float = 1e4
    wp: float = 1.0
    wv: float = 0.0
    a1: float = 1e-3
    a2: float = 0.0
    b1: float = 0.0
    b2: float = 0.0
    c1: float = 0.0
    c2: float = 0.0
    Kp0: float = 0.0
    Kd0: float = 0.0

    name: ClassVar[str] = "adaptive-impedance"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (isinstance(self.force_axis, int) and 0 <= self.force_axis < self.m):
            raise ValidationError(
                "force_axis",
                f"must index the task axes 0..{self.m - 1}, got {self.force_axis!r}",
            )
        if not (math.isfinite(self.ke_hat) and self.ke_hat > 0):
            raise ValidationError(
                "ke_hat", f"must be a positive stiffness (N/m), got {self.ke_hat!r}"
            )
        for f in ("xe_hat", "wp", "wv", "a1", "a2", "b1", "b2", "c1", "c2", "Kp0", "Kd0"):
            if not math.isfinite(getattr(self, f)):
                raise ValidationError(f, f"must be a finite number, got {getattr(self, f)!r}")

    def _fill(self, w: np.ndarray, ctx: SimContext) -> None:
        super()._fill(w, ctx)
        a = self.force_axis
        fd0 = float(self.f_d.table(self.m)[1][0, a])
        w["law"], w["fa"], w["ke_hat"], w["fd0"] = 1, a, self.ke_hat, fd0
        for f in ("wp", "wv", "a1", "a2", "b1", "b2", "c1", "c2"):
            w[f] = getattr(self, f)
        # g(0), Kp(0), Kd(0), then the integrals of q, q e_f, q e_f'
        w["ad"][0, 0] = self.xe_hat + fd0 / self.ke_hat + fd0 / float(self.K[a])
        w["ad"][0, 1], w["ad"][0, 2] = self.Kp0, self.Kd0

    def stats(self, state: TaskState) -> dict[str, Any]:
        w = state.ws[0]
        ad = w["ad"]
        return {
            "g": float(ad[0] + self.a1 * ad[3]),
            "Kp": float(ad[1] + self.b1 * ad[4]),
            "Kd": float(ad[2] + self.c1 * ad[5]),
        }
