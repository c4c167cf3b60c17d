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
from typing import TYPE_CHECKING

import numpy as np

from armbench.util.jit import njit

if TYPE_CHECKING:
    from armbench.model.robot import Robot

__all__ = ["CHAIN", "MAX_JOINTS", "chain", "tool_kinematics", "tool_offset"]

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
    ``Jac[0:3, :n]`` (base frame) of the chain in ``joints`` (records with R, p, axis,
    prismatic: joint placement in the parent, unit axis); ``tool_p`` is the tool point in
    the last joint frame. ``Jac`` is (6, >= n): rows 3-5 are scratch (joint origins)."""
    n = q.shape[0]
    w00, w01, w02, w10, w11, w12, w20, w21, w22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
    o0 = o1 = o2 = 0.0
    for i in range(n):
        J = joints[i]
        P, R = J.p, J.R
        # origin of joint frame i: o += W p; W = W R
        o0, o1, o2 = (
            o0 + w00 * P[0] + w01 * P[1] + w02 * P[2],
            o1 + w10 * P[0] + w11 * P[1] + w12 * P[2],
            o2 + w20 * P[0] + w21 * P[1] + w22 * P[2],
        )
        a00 = w00 * R[0, 0] + w01 * R[1, 0] + w02 * R[2, 0]
        a01 = w00 * R[0, 1] + w01 * R[1, 1] + w02 * R[2, 1]
        a02 = w00 * R[0, 2] + w01 * R[1, 2] + w02 * R[2, 2]
        a10 = w10 * R[0, 0] + w11 * R[1, 0] + w12 * R[2, 0]
        a11 = w10 * R[0, 1] + w11 * R[1, 1] + w12 * R[2, 1]
        a12 = w10 * R[0, 2] + w11 * R[1, 2] + w12 * R[2, 2]
        a20 = w20 * R[0, 0] + w21 * R[1, 0] + w22 * R[2, 0]
        a21 = w20 * R[0, 1] + w21 * R[1, 1] + w22 * R[2, 1]
        a22 = w20 * R[0, 2] + w21 * R[1, 2] + w22 * R[2, 2]
        x0, x1, x2 = J.axis[0], J.axis[1], J.axis[2]
        z0 = a00 * x0 + a01 * x1 + a02 * x2
        z1 = a10 * x0 + a11 * x1 + a12 * x2
        z2 = a20 * x0 + a21 * x1 + a22 * x2
        Jac[0, i], Jac[1, i], Jac[2, i] = z0, z1, z2
        Jac[3, i], Jac[4, i], Jac[5, i] = o0, o1, o2
        if J.prismatic:
            o0, o1, o2 = o0 + z0 * q[i], o1 + z1 * q[i], o2 + z2 * q[i]
            w00, w01, w02, w10, w11, w12, w20, w21, w22 = (
                a00,
                a01,
                a02,
                a10,
                a11,
                a12,
                a20,
                a21,
                a22,
            )
        else:
            # W = A Rj(axis, q): each row r of A becomes c r + s (r x a) + (1 - c)(r . a) a
            s, c = math.sin(q[i]), math.cos(q[i])
            t = 1.0 - c
            d = (a00 * x0 + a01 * x1 + a02 * x2) * t
            w00 = c * a00 + s * (a01 * x2 - a02 * x1) + d * x0
            w01 = c * a01 + s * (a02 * x0 - a00 * x2) + d * x1
            w02 = c * a02 + s * (a00 * x1 - a01 * x0) + d * x2
            d = (a10 * x0 + a11 * x1 + a12 * x2) * t
            w10 = c * a10 + s * (a11 * x2 - a12 * x1) + d * x0
            w11 = c * a11 + s * (a12 * x0 - a10 * x2) + d * x1
            w12 = c * a12 + s * (a10 * x1 - a11 * x0) + d * x2
            d = (a20 * x0 + a21 * x1 + a22 * x2) * t
            w20 = c * a20 + s * (a21 * x2 - a22 * x1) + d * x0
            w21 = c * a21 + s * (a22 * x0 - a20 * x2) + d * x1
            w22 = c * a22 + s * (a20 * x1 - a21 * x0) + d * x2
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
