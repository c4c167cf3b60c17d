"""The kinematic chain as compiled code reads it: one record per joint (dtype
:data:`CHAIN`: placement in the parent, unit axis, joint kind, spatial inertia at the joint
origin, reflected rotor inertia), built once from the Robot's Pinocchio model by
:func:`chain`, and the free compiled functions over it.

The plant's joint records (:data:`armbench.sim.plant.JOINT`) extend these fields, so the
same functions serve the plant, the controllers and contact: numba compiles them for any
record array that carries the chain's fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from armbench.util.errors import ValidationError
from armbench.util.jit import njit

if TYPE_CHECKING:
    from armbench.model.robot import Robot

__all__ = [
    "ABA_SCRATCH",
    "ABA_WORK",
    "ArmSketch",
    "CHAIN",
    "aba",
    "MAX_JOINTS",
    "NO_BASIS",
    "N_PARAMS",
    "RNEAWork",
    "RegressorWork",
    "chain",
    "crba",
    "gravity_a0",
    "joint_pose",
    "regressor",
    "rnea",
    "set_inertias",
    "sl_regressor",
    "tool_kinematics",
    "tool_offset",
]

f8 = np.float64
CHAIN = np.dtype(
    [
        ("R", f8, (3, 3)),  # joint placement in the parent: rotation
        ("p", f8, 3),  # and origin
        ("axis", f8, 3),
        ("prismatic", np.bool_),
        ("I6", f8, (6, 6)),  # spatial inertia at the joint origin (angular; linear)
        ("armature", f8),  # reflected rotor inertia N^2 Jm
    ]
)
MAX_JOINTS = 12  # columns of the compiled Jacobian scratch


def chain(robot: Robot) -> np.ndarray:
    """The chain records of ``robot`` (read-only; dtype :data:`CHAIN`)."""
    m = robot.model_actuated
    n = robot.n
    C = np.zeros(n, CHAIN)
    for j in range(n):
        M = m.jointPlacements[j + 1]
        C["R"][j] = M.rotation
        C["p"][j] = M.translation
        lk = robot.links[j]
        C["axis"][j] = lk.axis
        C["prismatic"][j] = lk.joint_type != "revolute"
        Y = m.inertias[j + 1]
        c = np.asarray(Y.lever)
        cx = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
        I6 = C["I6"][j]
        I6[:3, :3] = np.asarray(Y.inertia) + Y.mass * cx @ cx.T
        I6[:3, 3:] = Y.mass * cx
        I6[3:, :3] = Y.mass * cx.T
        I6[3:, 3:] = Y.mass * np.eye(3)
    C["armature"] = np.asarray(m.armature, dtype=float)
    C.flags.writeable = False
    return C


def tool_offset(robot: Robot) -> np.ndarray:
    """The tool point in the last joint's frame [m] (the Robot's tool frame origin)."""
    return np.array((robot.links[-1].frame @ robot.tool)[:3, 3], dtype=float)


@njit
def tool_kinematics(joints, tool_p, q, qd, pos, vel, Jac):  # pragma: no cover - numba
    """Tool point ``pos`` (3,), its velocity ``vel`` = J qd and the position Jacobian
    ``Jac[0:3, :n]`` (base frame) of the chain in ``joints`` (records with the chain's
    fields); ``tool_p`` is the tool point in the last joint frame. ``Jac`` is (6, >= n):
    rows 3-5 are scratch (joint origins). Frames compose by :func:`joint_pose`."""
    n = q.shape[0]
    w00, w01, w02, w10, w11, w12, w20, w21, w22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    o0 = o1 = o2 = 0.0
    for i in range(n):
        J = joints[i]
        e00, e01, e02, e10, e11, e12, e20, e21, e22, r0, r1, r2 = joint_pose(J, q[i])
        # the joint frame in the base: o += W r, W = W E
        o0, o1, o2 = (
            o0 + w00 * r0 + w01 * r1 + w02 * r2,
            o1 + w10 * r0 + w11 * r1 + w12 * r2,
            o2 + w20 * r0 + w21 * r1 + w22 * r2,
        )
        w00, w01, w02, w10, w11, w12, w20, w21, w22 = (
            w00 * e00 + w01 * e10 + w02 * e20,
            w00 * e01 + w01 * e11 + w02 * e21,
            w00 * e02 + w01 * e12 + w02 * e22,
            w10 * e00 + w11 * e10 + w12 * e20,
            w10 * e01 + w11 * e11 + w12 * e21,
            w10 * e02 + w11 * e12 + w12 * e22,
            w20 * e00 + w21 * e10 + w22 * e20,
            w20 * e01 + w21 * e11 + w22 * e21,
            w20 * e02 + w21 * e12 + w22 * e22,
        )
        # the axis in the base (the joint's own motion leaves it fixed) and, for a
        # revolute joint, the origin it turns about (a prismatic column needs none)
        x0, x1, x2 = J.axis[0], J.axis[1], J.axis[2]
        Jac[0, i] = w00 * x0 + w01 * x1 + w02 * x2
        Jac[1, i] = w10 * x0 + w11 * x1 + w12 * x2
        Jac[2, i] = w20 * x0 + w21 * x1 + w22 * x2
        Jac[3, i], Jac[4, i], Jac[5, i] = o0, o1, o2
    p0 = o0 + w00 * tool_p[0] + w01 * tool_p[1] + w02 * tool_p[2]
    p1 = o1 + w10 * tool_p[0] + w11 * tool_p[1] + w12 * tool_p[2]
    p2 = o2 + w20 * tool_p[0] + w21 * tool_p[1] + w22 * tool_p[2]
    pos[0], pos[1], pos[2] = p0, p1, p2
    v0 = v1 = v2 = 0.0
    for i in range(n):
        z0, z1, z2 = Jac[0, i], Jac[1, i], Jac[2, i]
        if not joints[i].prismatic:
            r0, r1, r2 = p0 - Jac[3, i], p1 - Jac[4, i], p2 - Jac[5, i]
            Jac[0, i] = z1 * r2 - z2 * r1
            Jac[1, i] = z2 * r0 - z0 * r2
            Jac[2, i] = z0 * r1 - z1 * r0
        v0 += Jac[0, i] * qd[i]
        v1 += Jac[1, i] * qd[i]
        v2 += Jac[2, i] * qd[i]
    vel[0], vel[1], vel[2] = v0, v1, v2


@njit
def joint_pose(J, qi):  # pragma: no cover - numba
    """The pose of joint frame i in its parent at joint value ``qi``: E = R_T R_J (row by
    row, 9 floats) and r = p_T + R_T p_J (3 floats), for a chain record ``J`` (placement
    R_T, p_T; unit axis; revolute: R_J the rotation about the axis by qi, p_J = 0;
    prismatic: R_J = I, p_J = axis qi). The one joint transform of every chain kernel."""
    ax0, ax1, ax2 = J.axis[0], J.axis[1], J.axis[2]
    if not J.prismatic:
        sn, co = math.sin(qi), math.cos(qi)
        t = 1.0 - co
        j00 = co + ax0 * ax0 * t
        j01 = ax0 * ax1 * t - ax2 * sn
        j02 = ax0 * ax2 * t + ax1 * sn
        j10 = ax1 * ax0 * t + ax2 * sn
        j11 = co + ax1 * ax1 * t
        j12 = ax1 * ax2 * t - ax0 * sn
        j20 = ax2 * ax0 * t - ax1 * sn
        j21 = ax2 * ax1 * t + ax0 * sn
        j22 = co + ax2 * ax2 * t
        pj0 = pj1 = pj2 = 0.0
    else:
        j00, j01, j02 = 1.0, 0.0, 0.0
        j10, j11, j12 = 0.0, 1.0, 0.0
        j20, j21, j22 = 0.0, 0.0, 1.0
        pj0, pj1, pj2 = ax0 * qi, ax1 * qi, ax2 * qi
    R, p = J.R, J.p
    e00 = R[0, 0] * j00 + R[0, 1] * j10 + R[0, 2] * j20
    e01 = R[0, 0] * j01 + R[0, 1] * j11 + R[0, 2] * j21
    e02 = R[0, 0] * j02 + R[0, 1] * j12 + R[0, 2] * j22
    e10 = R[1, 0] * j00 + R[1, 1] * j10 + R[1, 2] * j20
    e11 = R[1, 0] * j01 + R[1, 1] * j11 + R[1, 2] * j21
    e12 = R[1, 0] * j02 + R[1, 1] * j12 + R[1, 2] * j22
    e20 = R[2, 0] * j00 + R[2, 1] * j10 + R[2, 2] * j20
    e21 = R[2, 0] * j01 + R[2, 1] * j11 + R[2, 2] * j21
    e22 = R[2, 0] * j02 + R[2, 1] * j12 + R[2, 2] * j22
    r0 = p[0] + R[0, 0] * pj0 + R[0, 1] * pj1 + R[0, 2] * pj2
    r1 = p[1] + R[1, 0] * pj0 + R[1, 1] * pj1 + R[1, 2] * pj2
    r2 = p[2] + R[2, 0] * pj0 + R[2, 1] * pj1 + R[2, 2] * pj2
    return e00, e01, e02, e10, e11, e12, e20, e21, e22, r0, r1, r2


def gravity_a0(robot: Robot) -> np.ndarray:
    """The base acceleration (angular; linear) that stands for gravity in :func:`rnea`
    and :func:`aba`: (0, -g)."""
    a0 = np.zeros(6)
    a0[3:] = -robot.gravity_acc
    return a0


class RNEAWork(NamedTuple):
    """Scratch memory of :func:`rnea` for an n-joint chain (allocate once per run)."""

    E: np.ndarray  # (n, 3, 3) rotation of each joint frame in its parent
    r: np.ndarray  # (n, 3) its origin in the parent
    v: np.ndarray  # (n, 6) spatial velocities
    a: np.ndarray  # (n, 6) spatial accelerations
    f: np.ndarray  # (n, 6) spatial forces
    zero: np.ndarray  # (n,) zeros, for calls without velocity or acceleration

    @classmethod
    def alloc(cls, n: int) -> RNEAWork:
        return cls(
            np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 6)), np.zeros((n, 6)),
            np.zeros((n, 6)), np.zeros(n),
        )  # fmt: skip


@njit
def _poses(chain, E, r, q):  # pragma: no cover - numba
    """Each joint frame's pose in its parent at ``q`` (:func:`joint_pose`): rotation
    ``E[i]`` and origin ``r[i]``."""
    for i in range(q.shape[0]):
        e = joint_pose(chain[i], q[i])
        E[i, 0, 0], E[i, 0, 1], E[i, 0, 2] = e[0], e[1], e[2]
        E[i, 1, 0], E[i, 1, 1], E[i, 1, 2] = e[3], e[4], e[5]
        E[i, 2, 0], E[i, 2, 1], E[i, 2, 2] = e[6], e[7], e[8]
        r[i, 0], r[i, 1], r[i, 2] = e[9], e[10], e[11]


@njit
def _motion(chain, a0, E, r, v, a, qd, qdd, g_scale):  # pragma: no cover - numba
    """RNEA's forward recursion (Featherstone 2008, Table 5.1) over the poses of
    :func:`_poses`: the spatial velocity ``v[i]`` and acceleration ``a[i]`` of every body
    (angular; linear, its own coordinates) for joint rates ``qd`` and accelerations
    ``qdd``, the base accelerating by ``g_scale a0`` (gravity)."""
    n = qd.shape[0]
    for i in range(n):
        Ji = chain[i]
        ax0, ax1, ax2 = Ji.axis[0], Ji.axis[1], Ji.axis[2]
        # parent motion (w, v) moved to this origin and into these coordinates:
        # w' = E^T w, v' = E^T (v - r x w); base: v = 0, a = g_scale a0
        for k in range(2):
            if i == 0:
                w0 = w1 = w2 = l0 = l1 = l2 = 0.0
                if k == 1:
                    w0, w1, w2 = g_scale * a0[0], g_scale * a0[1], g_scale * a0[2]
                    l0, l1, l2 = g_scale * a0[3], g_scale * a0[4], g_scale * a0[5]
            else:
                src = v[i - 1] if k == 0 else a[i - 1]
                w0, w1, w2, l0, l1, l2 = src[0], src[1], src[2], src[3], src[4], src[5]
            x = _motion_to_child(E, r, i, w0, w1, w2, l0, l1, l2)
            dst = v[i] if k == 0 else a[i]
            dst[0], dst[1], dst[2], dst[3], dst[4], dst[5] = x
        # joint velocity S qd and acceleration S qdd + v x (S qd)
        k0 = 0 if not Ji.prismatic else 3
        sd0, sd1, sd2 = ax0 * qd[i], ax1 * qd[i], ax2 * qd[i]
        vi = v[i]
        ai = a[i]
        # v x vJ before adding vJ to v (vJ x vJ = 0, so the order does not matter)
        if k0 == 0:  # vJ = (sd, 0): v x vJ = (w x sd, vl x sd)
            c0 = vi[1] * sd2 - vi[2] * sd1
            c1 = vi[2] * sd0 - vi[0] * sd2
            c2 = vi[0] * sd1 - vi[1] * sd0
            c3 = vi[4] * sd2 - vi[5] * sd1
            c4 = vi[5] * sd0 - vi[3] * sd2
            c5 = vi[3] * sd1 - vi[4] * sd0
        else:  # vJ = (0, sd): v x vJ = (0, w x sd)
            c0 = c1 = c2 = 0.0
            c3 = vi[1] * sd2 - vi[2] * sd1
            c4 = vi[2] * sd0 - vi[0] * sd2
            c5 = vi[0] * sd1 - vi[1] * sd0
        vi[k0] += sd0
        vi[k0 + 1] += sd1
        vi[k0 + 2] += sd2
        ai[0] += c0
        ai[1] += c1
        ai[2] += c2
        ai[3] += c3
        ai[4] += c4
        ai[5] += c5
        ai[k0] += ax0 * qdd[i]
        ai[k0 + 1] += ax1 * qdd[i]
        ai[k0 + 2] += ax2 * qdd[i]


@njit
def _motion_to_child(E, r, i, w0, w1, w2, l0, l1, l2):  # pragma: no cover - numba
    """A spatial motion (angular; linear) at the parent's origin, in its coordinates, seen
    at joint i's origin in joint i's: w' = E^T w, l' = E^T (l - r x w)."""
    m0 = l0 - (r[i, 1] * w2 - r[i, 2] * w1)
    m1 = l1 - (r[i, 2] * w0 - r[i, 0] * w2)
    m2 = l2 - (r[i, 0] * w1 - r[i, 1] * w0)
    return (
        E[i, 0, 0] * w0 + E[i, 1, 0] * w1 + E[i, 2, 0] * w2,
        E[i, 0, 1] * w0 + E[i, 1, 1] * w1 + E[i, 2, 1] * w2,
        E[i, 0, 2] * w0 + E[i, 1, 2] * w1 + E[i, 2, 2] * w2,
        E[i, 0, 0] * m0 + E[i, 1, 0] * m1 + E[i, 2, 0] * m2,
        E[i, 0, 1] * m0 + E[i, 1, 1] * m1 + E[i, 2, 1] * m2,
        E[i, 0, 2] * m0 + E[i, 1, 2] * m1 + E[i, 2, 2] * m2,
    )


@njit
def _force_to_parent(E, r, i, f0, f1, f2, f3, f4, f5):  # pragma: no cover - numba
    """A spatial force (moment; force) at joint i's origin, in its coordinates, moved to
    the parent's: f_p = E f, n_p = E n + r x (E f)."""
    n0 = E[i, 0, 0] * f0 + E[i, 0, 1] * f1 + E[i, 0, 2] * f2
    n1 = E[i, 1, 0] * f0 + E[i, 1, 1] * f1 + E[i, 1, 2] * f2
    n2 = E[i, 2, 0] * f0 + E[i, 2, 1] * f1 + E[i, 2, 2] * f2
    g0 = E[i, 0, 0] * f3 + E[i, 0, 1] * f4 + E[i, 0, 2] * f5
    g1 = E[i, 1, 0] * f3 + E[i, 1, 1] * f4 + E[i, 1, 2] * f5
    g2 = E[i, 2, 0] * f3 + E[i, 2, 1] * f4 + E[i, 2, 2] * f5
    return (
        n0 + r[i, 1] * g2 - r[i, 2] * g1,
        n1 + r[i, 2] * g0 - r[i, 0] * g2,
        n2 + r[i, 0] * g1 - r[i, 1] * g0,
        g0,
        g1,
        g2,
    )


@njit
def rnea(chain, a0, work, q, qd, qdd, g_scale, tau):  # pragma: no cover - numba
    """Recursive Newton-Euler inverse dynamics of a serial chain (Featherstone 2008,
    Table 5.1), spatial vectors (angular; linear) in joint coordinates: writes
    ``tau = M(q) qdd + C(q, qd) qd + g_scale g(q)`` (no friction, no rotor terms) into
    ``tau``. ``chain``: the chain records (:data:`CHAIN`; link side: the armature is not
    used), ``a0`` the base acceleration that stands for gravity (:func:`gravity_a0`),
    ``work``: :class:`RNEAWork` (or any scratch with its fields). Allocates nothing;
    ``tests/test_robot.py`` checks it against ``pinocchio.rnea``."""
    n = q.shape[0]
    E, r, v, a, f = work.E, work.r, work.v, work.a, work.f
    _poses(chain, E, r, q)
    _motion(chain, a0, E, r, v, a, qd, qdd, g_scale)
    for i in range(n):
        Ji = chain[i]
        vi = v[i]
        ai = a[i]
        # f = I a + v x* (I v)
        fi = f[i]
        h = fi  # I v first, read into scalars, then fi = I a + v x* (I v)
        for c in range(6):
            acc = 0.0
            for d in range(6):
                acc += Ji.I6[c, d] * vi[d]
            h[c] = acc
        h0, h1, h2, h3, h4, h5 = h[0], h[1], h[2], h[3], h[4], h[5]
        x0 = vi[1] * h2 - vi[2] * h1 + vi[4] * h5 - vi[5] * h4
        x1 = vi[2] * h0 - vi[0] * h2 + vi[5] * h3 - vi[3] * h5
        x2 = vi[0] * h1 - vi[1] * h0 + vi[3] * h4 - vi[4] * h3
        x3 = vi[1] * h5 - vi[2] * h4
        x4 = vi[2] * h3 - vi[0] * h5
        x5 = vi[0] * h4 - vi[1] * h3
        for c in range(6):
            acc = 0.0
            for d in range(6):
                acc += Ji.I6[c, d] * ai[d]
            fi[c] = acc
        fi[0] += x0
        fi[1] += x1
        fi[2] += x2
        fi[3] += x3
        fi[4] += x4
        fi[5] += x5
    for i in range(n - 1, -1, -1):
        fi = f[i]
        ax = chain[i].axis
        k0 = 0 if not chain[i].prismatic else 3
        tau[i] = ax[0] * fi[k0] + ax[1] * fi[k0 + 1] + ax[2] * fi[k0 + 2]
        if i > 0:
            fp = f[i - 1]
            x = _force_to_parent(E, r, i, fi[0], fi[1], fi[2], fi[3], fi[4], fi[5])
            fp[0] += x[0]
            fp[1] += x[1]
            fp[2] += x[2]
            fp[3] += x[3]
            fp[4] += x[4]
            fp[5] += x[5]


@njit
def crba(chain, work, q, M):  # pragma: no cover - numba
    """Composite-rigid-body algorithm (Featherstone 2008, Table 6.2): the joint-space
    inertia ``M(q)`` (n x n, link side: the armature is not added) of the chain records'
    spatial inertias into ``M``. ``work``: :class:`RegressorWork` (its ``Ic``, the
    composite inertias). Allocates nothing."""
    n = q.shape[0]
    E, r, Ic = work.E, work.r, work.Ic
    _poses(chain, E, r, q)
    for i in range(n):
        for a in range(6):
            for b in range(6):
                Ic[i, a, b] = chain[i].I6[a, b]
    for i in range(n - 1, 0, -1):
        # the parent's composite inertia += X^T Ic_i X (X: motion parent -> i), by columns
        for c in range(6):
            u0, u1, u2 = 1.0 if c == 0 else 0.0, 1.0 if c == 1 else 0.0, 1.0 if c == 2 else 0.0
            u3, u4, u5 = 1.0 if c == 3 else 0.0, 1.0 if c == 4 else 0.0, 1.0 if c == 5 else 0.0
            x = _motion_to_child(E, r, i, u0, u1, u2, u3, u4, u5)
            h0 = h1 = h2 = h3 = h4 = h5 = 0.0
            for b in range(6):
                xb = x[b]
                h0 += Ic[i, 0, b] * xb
                h1 += Ic[i, 1, b] * xb
                h2 += Ic[i, 2, b] * xb
                h3 += Ic[i, 3, b] * xb
                h4 += Ic[i, 4, b] * xb
                h5 += Ic[i, 5, b] * xb
            y = _force_to_parent(E, r, i, h0, h1, h2, h3, h4, h5)
            for a in range(6):
                Ic[i - 1, a, c] += y[a]
    for i in range(n):
        ax = chain[i].axis
        k0 = 0 if not chain[i].prismatic else 3
        # F = Ic_i S_i, then moved toward the base: M_ji = S_j^T F
        f0 = f1 = f2 = f3 = f4 = f5 = 0.0
        for b in range(3):
            sb = ax[b]
            f0 += Ic[i, 0, k0 + b] * sb
            f1 += Ic[i, 1, k0 + b] * sb
            f2 += Ic[i, 2, k0 + b] * sb
            f3 += Ic[i, 3, k0 + b] * sb
            f4 += Ic[i, 4, k0 + b] * sb
            f5 += Ic[i, 5, k0 + b] * sb
        F = (f0, f1, f2, f3, f4, f5)
        j = i
        while True:
            aj = chain[j].axis
            kj = 0 if not chain[j].prismatic else 3
            Mij = aj[0] * F[kj] + aj[1] * F[kj + 1] + aj[2] * F[kj + 2]
            M[i, j] = Mij
            M[j, i] = Mij
            if j == 0:
                break
            F = _force_to_parent(E, r, j, F[0], F[1], F[2], F[3], F[4], F[5])
            j -= 1


# ------------------------------------------------------------------ the joint-torque regressor

N_PARAMS = 10  # standard inertial parameters per body (Pinocchio's order, see regressor)
_SL_C1 = 1.0 / math.sqrt(8.0)  # Slotine-Li regressor's first velocity weight


class RegressorWork(NamedTuple):
    """Scratch memory of :func:`regressor`, :func:`sl_regressor` and :func:`crba` for an
    n-joint chain (allocate once per run). It carries :class:`RNEAWork`'s fields, so
    :func:`rnea` runs on it too."""

    E: np.ndarray  # (n, 3, 3) rotation of each joint frame in its parent
    r: np.ndarray  # (n, 3) its origin in the parent
    v: np.ndarray  # (n, 6) spatial velocities
    a: np.ndarray  # (n, 6) spatial accelerations
    f: np.ndarray  # (n, 6) spatial forces (rnea)
    zero: np.ndarray  # (n,) zeros
    v2: np.ndarray  # (n, 6) the Slotine-Li regressor's second motion
    a2: np.ndarray  # (n, 6)
    qa: np.ndarray  # (n,) its two joint rates
    qb: np.ndarray  # (n,)
    B: np.ndarray  # (6, 10) one body's force regressor, moved toward the base
    Ic: np.ndarray  # (n, 6, 6) composite inertias (crba)

    @classmethod
    def alloc(cls, n: int) -> RegressorWork:
        return cls(
            np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros((n, 6)), np.zeros((n, 6)),
            np.zeros((n, 6)), np.zeros(n), np.zeros((n, 6)), np.zeros((n, 6)), np.zeros(n),
            np.zeros(n), np.zeros((6, N_PARAMS)), np.zeros((n, 6, 6)),
        )  # fmt: skip


@njit
def _body_regressor(vi, ai, wgt, B):  # pragma: no cover - numba
    """B += wgt Y_b(v, a): the body's spatial force f = I a + v x* (I v) (moment; force,
    at its joint origin, its coordinates) is Y_b pi, linear in its standard parameters
    pi = (m, h = m c, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) (inertia about the origin). With
    v = (w, l), a = (al, b0) and beta = b0 + w x l (the origin's classical acceleration):
    m: (0, beta); h: (h x beta, al x h + w x (w x h)); I: (I al + w x (I w), 0)."""
    w0, w1, w2, l0, l1, l2 = vi[0], vi[1], vi[2], vi[3], vi[4], vi[5]
    al0, al1, al2 = ai[0], ai[1], ai[2]
    b0 = ai[3] + w1 * l2 - w2 * l1
    b1 = ai[4] + w2 * l0 - w0 * l2
    b2 = ai[5] + w0 * l1 - w1 * l0
    # m
    B[3, 0] += wgt * b0
    B[4, 0] += wgt * b1
    B[5, 0] += wgt * b2
    # h = e_x, e_y, e_z: moment e_k x beta; force al x e_k + w w_k - e_k |w|^2
    ww = w0 * w0 + w1 * w1 + w2 * w2
    B[1, 1] -= wgt * b2
    B[2, 1] += wgt * b1
    B[3, 1] += wgt * (w0 * w0 - ww)
    B[4, 1] += wgt * (al2 + w1 * w0)
    B[5, 1] += wgt * (-al1 + w2 * w0)
    B[0, 2] += wgt * b2
    B[2, 2] -= wgt * b0
    B[3, 2] += wgt * (-al2 + w0 * w1)
    B[4, 2] += wgt * (w1 * w1 - ww)
    B[5, 2] += wgt * (al0 + w2 * w1)
    B[0, 3] -= wgt * b1
    B[1, 3] += wgt * b0
    B[3, 3] += wgt * (al1 + w0 * w2)
    B[4, 3] += wgt * (-al0 + w1 * w2)
    B[5, 3] += wgt * (w2 * w2 - ww)
    # I = (Ixx, Ixy, Iyy, Ixz, Iyz, Izz): I x = L(x) (those six), L(x) columns
    # (x0,0,0) (x1,x0,0) (0,x1,0) (x2,0,x0) (0,x2,x1) (0,0,x2); moment L(al) + w x L(w)
    for c in range(6):
        if c == 0:
            p0, p1, p2, s0, s1, s2 = al0, 0.0, 0.0, w0, 0.0, 0.0
        elif c == 1:
            p0, p1, p2, s0, s1, s2 = al1, al0, 0.0, w1, w0, 0.0
        elif c == 2:
            p0, p1, p2, s0, s1, s2 = 0.0, al1, 0.0, 0.0, w1, 0.0
        elif c == 3:
            p0, p1, p2, s0, s1, s2 = al2, 0.0, al0, w2, 0.0, w0
        elif c == 4:
            p0, p1, p2, s0, s1, s2 = 0.0, al2, al1, 0.0, w2, w1
        else:
            p0, p1, p2, s0, s1, s2 = 0.0, 0.0, al2, 0.0, 0.0, w2
        B[0, 4 + c] += wgt * (p0 + w1 * s2 - w2 * s1)
        B[1, 4 + c] += wgt * (p1 + w2 * s0 - w0 * s2)
        B[2, 4 + c] += wgt * (p2 + w0 * s1 - w1 * s0)


@njit
def _propagate(chain, E, r, j, B, cols, Y, col):  # pragma: no cover - numba
    """The first ``cols`` columns of body j's force regressor ``B`` into columns ``col``...
    of ``Y``: row i (i <= j) is S_i^T of them moved to joint i's frame (``B`` is
    overwritten on the way)."""
    for i in range(j, -1, -1):
        ax = chain[i].axis
        k0 = 0 if not chain[i].prismatic else 3
        for c in range(cols):
            Y[i, col + c] = ax[0] * B[k0, c] + ax[1] * B[k0 + 1, c] + ax[2] * B[k0 + 2, c]
        if i > 0:
            for c in range(cols):
                f0, f1, f2, f3, f4, f5 = B[0, c], B[1, c], B[2, c], B[3, c], B[4, c], B[5, c]
                x = _force_to_parent(E, r, i, f0, f1, f2, f3, f4, f5)
                B[0, c], B[1, c], B[2, c], B[3, c], B[4, c], B[5, c] = x


@njit
def _backward(chain, work, two, basis, Y):  # pragma: no cover - numba
    """Each body's force regressor from the motions in ``work`` (``two``: 2 Y_b(v, a) -
    Y_b(v2, a2)), folded with ``basis[j]`` when ``basis`` has rows, moved toward the base
    into ``Y``; a body moves no joint before it, so the rest of ``Y`` is 0."""
    n = Y.shape[0]
    reduced = basis.shape[0] > 0
    w = N_PARAMS if not reduced else 1  # columns per body
    B = work.B
    for j in range(n):
        for a in range(6):
            for c in range(N_PARAMS):
                B[a, c] = 0.0
        if two:
            _body_regressor(work.v[j], work.a[j], 2.0, B)
            _body_regressor(work.v2[j], work.a2[j], -1.0, B)
        else:
            _body_regressor(work.v[j], work.a[j], 1.0, B)
        if reduced:  # B[:, 0] = B basis[j]
            for a in range(6):
                acc = 0.0
                for c in range(N_PARAMS):
                    acc += B[a, c] * basis[j, c]
                B[a, 0] = acc
        _propagate(chain, work.E, work.r, j, B, w, Y, w * j)
    for i in range(n):
        for c in range(w * i):
            Y[i, c] = 0.0


NO_BASIS = np.zeros((0, N_PARAMS))  # the regressors' basis argument: all 10 n parameters


@njit
def regressor(chain, a0, work, q, qd, qdd, g_scale, basis, Y):  # pragma: no cover - numba
    """The joint-torque regressor ``Y`` (n x 10 n) with ``Y pi = M(q) qdd + C(q, qd) qd +
    g_scale g(q)`` (the :func:`rnea` torque) for the standard inertial parameters ``pi`` of
    every body in Pinocchio's order (``Robot.inertial_parameters``: m, m c_x, m c_y,
    m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz about the joint frame origin): each body's
    force regressor (Atkeson, An and Hollerbach 1986) moved toward the base and projected
    on the joint axes, Pinocchio's ``computeJointTorqueRegressor`` compiled
    (``tests/test_chain.py``). Only the kinematics of ``chain`` are read.

    ``basis``: :data:`NO_BASIS`, or one row of 10 per body for a reduced set with one
    parameter per body, ``pi_j = theta_j basis[j]`` (the adaptive laws' "links": the
    masses at the model's shapes); ``Y`` is then n x n, the full regressor times that
    block-diagonal basis, at a tenth of the backward pass. ``work``:
    :class:`RegressorWork`; allocates nothing."""
    _poses(chain, work.E, work.r, q)
    _motion(chain, a0, work.E, work.r, work.v, work.a, qd, qdd, g_scale)
    _backward(chain, work, False, basis, Y)


@njit
def sl_regressor(chain, a0, work, q, qd, qr_d, qr_dd, basis, Y):  # pragma: no cover - numba
    """Slotine and Li's regressor ``Y`` (n x 10 n, or n x n with a ``basis`` as in
    :func:`regressor`): ``Y pi = M(q) qr_dd + C(q, qd) qr_d + g(q)`` with the
    Christoffel-symbol ``C`` (Pinocchio's ``computeCoriolisMatrix``). ``C(q, qd) qr_d`` is
    a symmetric bilinear form in (qd, qr_d) whose diagonal is the velocity term of
    :func:`regressor`, so by polarization, weighting the two motions so that inertia and
    gravity come out once (exact, not a difference quotient)::

        Y = 2 Y(q, (qd + qr_d) / sqrt 8, qr_dd) - Y(q, (qd - qr_d) / 2, qr_dd)

    (``armbench.control.slotine_li``), summed per body before the one backward pass.
    ``work``: :class:`RegressorWork`; allocates nothing."""
    qa, qb = work.qa, work.qb
    for i in range(q.shape[0]):
        qa[i] = (qd[i] + qr_d[i]) * _SL_C1
        qb[i] = (qd[i] - qr_d[i]) * 0.5
    E, r = work.E, work.r
    _poses(chain, E, r, q)
    _motion(chain, a0, E, r, work.v, work.a, qa, qr_dd, 1.0)
    _motion(chain, a0, E, r, work.v2, work.a2, qb, qr_dd, 1.0)
    _backward(chain, work, True, basis, Y)


@njit
def set_inertias(chain, phi):  # pragma: no cover - numba
    """Write the spatial inertias ``chain[i].I6`` (a writable copy of :data:`CHAIN`
    records) from standard inertial parameters ``phi`` (10 per body, the order of
    :func:`regressor`): ``[[I, h x], [(h x)^T, m 1]]``, so :func:`rnea` on the records is
    ``regressor(...) @ phi``."""
    for i in range(chain.shape[0]):
        b = N_PARAMS * i
        m, h0, h1, h2 = phi[b], phi[b + 1], phi[b + 2], phi[b + 3]
        I6 = chain[i].I6
        I6[0, 0], I6[0, 1], I6[1, 1] = phi[b + 4], phi[b + 5], phi[b + 6]
        I6[0, 2], I6[1, 2], I6[2, 2] = phi[b + 7], phi[b + 8], phi[b + 9]
        I6[1, 0], I6[2, 0], I6[2, 1] = I6[0, 1], I6[0, 2], I6[1, 2]
        I6[0, 3], I6[0, 4], I6[0, 5] = 0.0, -h2, h1
        I6[1, 3], I6[1, 4], I6[1, 5] = h2, 0.0, -h0
        I6[2, 3], I6[2, 4], I6[2, 5] = -h1, h0, 0.0
        for a in range(3):
            for c in range(3):
                I6[3 + a, c] = I6[c, 3 + a]
                I6[3 + a, 3 + c] = m if a == c else 0.0


# the articulated-body algorithm's scratch: one record per joint, one for the whole chain
ABA_WORK = np.dtype(
    [
        ("X", f8, (6, 6)),
        ("v", f8, 6),
        ("c", f8, 6),
        ("IA", f8, (6, 6)),
        ("pA", f8, 6),
        ("U", f8, 6),
        ("D", f8),
        ("u", f8),
        ("S", f8, 6),
    ]
)
ABA_SCRATCH = np.dtype(
    [
        ("Rj", f8, (3, 3)),
        ("Rt", f8, (3, 3)),
        ("pt", f8, 3),
        ("vp", f8, 6),
        ("h", f8, 6),
        ("Ia", f8, (6, 6)),
        ("pa", f8, 6),
        ("T", f8, (6, 6)),
        ("ap", f8, 6),
        ("aprev", f8, 6),
    ]
)


@njit
def aba(joints, a0, q, qd, tau, out, work, scratch):  # pragma: no cover - numba
    """Articulated-body algorithm, Featherstone (2008) Table 7.1, serial chain of 1-DOF
    joints; spatial vectors (angular; linear) in joint coordinates: qdd into ``out`` for
    joint torques ``tau`` (armature included: ``joints.armature``), ``a0`` gravity as a base
    acceleration (:func:`gravity_a0`). ``joints``: records with the chain's fields (CHAIN,
    or the plant's JOINT that extends them); ``work``/``scratch``: records with the fields
    of ABA_WORK (one per joint) and ABA_SCRATCH (one). Per-joint quantities
    live in the joint's records (``Ji = joints[i]``, ``wi = work[i]``, parent ``wp``): their
    fields are fixed-shape arrays, which numba indexes with constant strides."""
    sc = scratch[0]
    n = q.size
    for i in range(n):
        wi, Ji = work[i], joints[i]
        wp = work[i - 1] if i > 0 else wi
        ax0, ax1, ax2 = Ji.axis[0], Ji.axis[1], Ji.axis[2]
        for a in range(6):
            wi.S[a] = 0.0
        if not Ji.prismatic:
            wi.S[0], wi.S[1], wi.S[2] = ax0, ax1, ax2
        else:
            wi.S[3], wi.S[4], wi.S[5] = ax0, ax1, ax2
        # child pose in parent: rotation Rt = R_T R_J, origin pt = p_T + R_T p_J
        e = joint_pose(Ji, q[i])
        sc.Rt[0, 0], sc.Rt[0, 1], sc.Rt[0, 2] = e[0], e[1], e[2]
        sc.Rt[1, 0], sc.Rt[1, 1], sc.Rt[1, 2] = e[3], e[4], e[5]
        sc.Rt[2, 0], sc.Rt[2, 1], sc.Rt[2, 2] = e[6], e[7], e[8]
        sc.pt[0], sc.pt[1], sc.pt[2] = e[9], e[10], e[11]
        # X = [E 0; -E px E], E = Rt^T
        for a in range(3):
            for b in range(3):
                wi.X[a, b] = sc.Rt[b, a]
                wi.X[a + 3, b + 3] = sc.Rt[b, a]
        # -E px: column b of px is p x e_b
        for a in range(3):
            e0, e1, e2 = sc.Rt[0, a], sc.Rt[1, a], sc.Rt[2, a]  # row a of E
            # (E px)[a, b] = sum_k E[a,k] px[k,b]; px = [[0,-p2,p1],[p2,0,-p0],[-p1,p0,0]]
            wi.X[a + 3, 0] = -(e1 * sc.pt[2] - e2 * sc.pt[1])
            wi.X[a + 3, 1] = -(-e0 * sc.pt[2] + e2 * sc.pt[0])
            wi.X[a + 3, 2] = -(e0 * sc.pt[1] - e1 * sc.pt[0])
        for a in range(6):
            sc.vp[a] = wp.v[a] if i > 0 else 0.0
        for a in range(6):
            acc = 0.0
            for b in range(6):
                acc += wi.X[a, b] * sc.vp[b]
            wi.v[a] = acc + wi.S[a] * qd[i]
        # c = v x (S qd)  (motion cross product)
        w0, w1, w2, l0, l1, l2 = wi.v[0], wi.v[1], wi.v[2], wi.v[3], wi.v[4], wi.v[5]
        m0, m1, m2 = wi.S[0] * qd[i], wi.S[1] * qd[i], wi.S[2] * qd[i]
        n0, n1, n2 = wi.S[3] * qd[i], wi.S[4] * qd[i], wi.S[5] * qd[i]
        wi.c[0] = w1 * m2 - w2 * m1
        wi.c[1] = w2 * m0 - w0 * m2
        wi.c[2] = w0 * m1 - w1 * m0
        wi.c[3] = w1 * n2 - w2 * n1 + l1 * m2 - l2 * m1
        wi.c[4] = w2 * n0 - w0 * n2 + l2 * m0 - l0 * m2
        wi.c[5] = w0 * n1 - w1 * n0 + l0 * m1 - l1 * m0
        for a in range(6):
            for b in range(6):
                wi.IA[a, b] = Ji.I6[a, b]
        # pA = v x* (I v)  (force cross product)
        for a in range(6):
            acc = 0.0
            for b in range(6):
                acc += Ji.I6[a, b] * wi.v[b]
            sc.h[a] = acc
        wi.pA[0] = w1 * sc.h[2] - w2 * sc.h[1] + l1 * sc.h[5] - l2 * sc.h[4]
        wi.pA[1] = w2 * sc.h[0] - w0 * sc.h[2] + l2 * sc.h[3] - l0 * sc.h[5]
        wi.pA[2] = w0 * sc.h[1] - w1 * sc.h[0] + l0 * sc.h[4] - l1 * sc.h[3]
        wi.pA[3] = w1 * sc.h[5] - w2 * sc.h[4]
        wi.pA[4] = w2 * sc.h[3] - w0 * sc.h[5]
        wi.pA[5] = w0 * sc.h[4] - w1 * sc.h[3]
    for i in range(n - 1, -1, -1):
        wi, Ji = work[i], joints[i]
        wp = work[i - 1] if i > 0 else wi
        for a in range(6):
            acc = 0.0
            for b in range(6):
                acc += wi.IA[a, b] * wi.S[b]
            wi.U[a] = acc
        d = Ji.armature
        sp = 0.0
        for a in range(6):
            d += wi.S[a] * wi.U[a]
            sp += wi.S[a] * wi.pA[a]
        wi.D = d
        wi.u = tau[i] - sp
        if i > 0:
            for a in range(6):
                for b in range(6):
                    sc.Ia[a, b] = wi.IA[a, b] - wi.U[a] * wi.U[b] / d
            for a in range(6):
                acc = wi.pA[a] + wi.U[a] * wi.u / d
                for b in range(6):
                    acc += sc.Ia[a, b] * wi.c[b]
                sc.pa[a] = acc
            # parent += X^T Ia X by blocks: with X = [E 0; -E rx E] and Ia = [A B; B^T C],
            # X^T Ia X = [A' - W - W^T - rx C' rx, B' + rx C'; (.)^T, C'], where
            # A' = E^T A E, B' = E^T B E, C' = E^T C E, W = B' rx (about half the
            # multiplications of the dense 6x6 product). T holds rx | A' / B' | C'.
            for a in range(3):
                for b in range(3):
                    acc = 0.0
                    for k in range(3):
                        acc -= wi.X[k, a] * wi.X[3 + k, b]
                    sc.T[a, b] = acc  # rx = -E^T (-E rx)
            for blk in range(3):
                ro = 0 if blk < 2 else 3
                co = 0 if blk == 0 else 3
                tr = 0 if blk == 0 else 3
                tc = 3 if blk != 1 else 0
                for a in range(3):
                    for b in range(3):
                        acc = 0.0
                        for k in range(3):
                            acc += sc.Ia[ro + a, co + k] * wi.X[k, b]
                        sc.Rj[a, b] = acc
                for a in range(3):
                    for b in range(3):
                        acc = 0.0
                        for k in range(3):
                            acc += wi.X[k, a] * sc.Rj[k, b]
                        sc.T[tr + a, tc + b] = acc
            for a in range(3):
                for b in range(3):
                    acc = 0.0  # rx C'
                    acc2 = 0.0  # W = B' rx
                    for k in range(3):
                        acc += sc.T[a, k] * sc.T[3 + k, 3 + b]
                        acc2 += sc.T[3 + a, k] * sc.T[k, b]
                    sc.Rt[a, b] = acc
                    sc.Rj[a, b] = acc2
            P = wp.IA
            for a in range(3):
                for b in range(3):
                    rcr = 0.0  # (rx C') rx
                    for k in range(3):
                        rcr += sc.Rt[a, k] * sc.T[k, b]
                    P[a, b] += sc.T[a, 3 + b] - sc.Rj[a, b] - sc.Rj[b, a] - rcr
                    tr_ab = sc.T[3 + a, b] + sc.Rt[a, b]
                    P[a, 3 + b] += tr_ab
                    P[3 + b, a] += tr_ab
                    P[3 + a, 3 + b] += sc.T[3 + a, 3 + b]
            for a in range(6):
                acc = 0.0
                for k in range(6):
                    acc += wi.X[k, a] * sc.pa[k]
                wp.pA[a] += acc
    for a in range(6):
        sc.aprev[a] = a0[a]
    for i in range(n):
        wi, Ji = work[i], joints[i]
        wp = work[i - 1] if i > 0 else wi
        for a in range(6):
            acc = wi.c[a]
            for b in range(6):
                acc += wi.X[a, b] * sc.aprev[b]
            sc.ap[a] = acc
        su = 0.0
        for a in range(6):
            su += wi.U[a] * sc.ap[a]
        out[i] = (wi.u - su) / wi.D
        for a in range(6):
            sc.aprev[a] = sc.ap[a] + wi.S[a] * out[i]
    return out


# ------------------------------------------------------------------ the arm's stick figure


@dataclass(frozen=True, eq=False)
class ArmSketch:
    """What a report needs to draw an arm, without the arm: per joint the placement in its
    parent (4 x 4, the base folded into the first), unit axis and kind, the fixed frame of
    each link (the DH display frames) and the tool frame in the last joint's frame.
    Plain data (``to_dict``/``from_dict``), so a stored result draws any arm - DH-built or
    perturbed - with no robot or scenario at hand; ``points(q)`` equals ``Robot.fk`` to
    round-off (tests/test_chain.py)."""

    base: np.ndarray  # (4, 4)
    placement: np.ndarray  # (n, 4, 4)
    axis: np.ndarray  # (n, 3)
    prismatic: np.ndarray  # (n,)
    frame: np.ndarray  # (n, 4, 4)
    tool: np.ndarray  # (4, 4) in the last joint's frame
    _records: np.ndarray = field(init=False, repr=False)  # the fields joint_pose reads

    @classmethod
    def of(cls, robot: Robot) -> ArmSketch:
        m = robot.model
        placement = np.array([m.jointPlacements[j + 1].homogeneous for j in range(robot.n)])
        return cls(
            base=np.asarray(robot.base, dtype=float),
            placement=placement,
            axis=np.array([lk.axis for lk in robot.links], dtype=float),
            prismatic=np.array([t == "prismatic" for t in robot.joint_types], dtype=bool),
            frame=np.array([lk.frame for lk in robot.links], dtype=float),
            tool=np.asarray(robot.links[-1].frame @ robot.tool, dtype=float),
        )

    def __post_init__(self) -> None:
        C = np.zeros(self.axis.shape[0], CHAIN)
        C["R"], C["p"] = self.placement[:, :3, :3], self.placement[:, :3, 3]
        C["axis"], C["prismatic"] = self.axis, self.prismatic
        object.__setattr__(self, "_records", C)

    @property
    def n(self) -> int:
        return int(self.axis.shape[0])

    def _joints(self, q: np.ndarray) -> list[np.ndarray]:
        """Each joint frame in the base at q, composed by :func:`joint_pose` (the one
        joint transform) over chain records made from the sketch."""
        C = self._records
        T, out = np.eye(4), []
        for i in range(self.n):
            e = joint_pose(C[i], float(q[i]))
            pose = np.eye(4)
            pose[:3, :3] = np.reshape(e[:9], (3, 3))
            pose[:3, 3] = e[9:]
            T = T @ pose
            out.append(T)
        return out

    def points(self, q: np.ndarray) -> np.ndarray:
        """(3, n + 2): the base origin, each link frame's origin, the tool point [m]."""
        Ts = self._joints(np.asarray(q, dtype=float))
        pts = [self.base[:3, 3]] + [(T @ F)[:3, 3] for T, F in zip(Ts, self.frame, strict=True)]
        pts.append((Ts[-1] @ self.tool)[:3, 3])
        return np.array(pts).T

    def tool_point(self, q: np.ndarray) -> np.ndarray:
        return (self._joints(np.asarray(q, dtype=float))[-1] @ self.tool)[:3, 3]

    def to_dict(self) -> dict[str, Any]:
        return {
            "base": self.base.tolist(),
            "placement": self.placement.tolist(),
            "axis": self.axis.tolist(),
            "prismatic": [bool(b) for b in self.prismatic],
            "frame": self.frame.tolist(),
            "tool": self.tool.tolist(),
        }

    @classmethod
    def from_dict(cls, d: Any, field_: str = "arm") -> ArmSketch:
        """The sketch of :meth:`to_dict` (a ValidationError naming ``field_`` when damaged)."""
        try:
            s = cls(
                base=np.array(d["base"], dtype=float).reshape(4, 4),
                placement=np.array(d["placement"], dtype=float).reshape(-1, 4, 4),
                axis=np.array(d["axis"], dtype=float).reshape(-1, 3),
                prismatic=np.array(d["prismatic"], dtype=bool).reshape(-1),
                frame=np.array(d["frame"], dtype=float).reshape(-1, 4, 4),
                tool=np.array(d["tool"], dtype=float).reshape(4, 4),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise ValidationError(field_, f"is not an arm sketch ({e})") from None
        n = s.n
        if not (s.placement.shape[0] == s.prismatic.size == s.frame.shape[0] == n >= 1):
            raise ValidationError(field_, "joint counts of the arm sketch disagree")
        return s
