"""URDF export and import for serial chains.

Export writes one URDF ``<link>`` per armbench link (inertial at the centre of mass, in
joint-frame axes), one ``<joint>`` per joint (origin = the joint placement, axis, limits,
``<dynamics damping=Fv friction=Fc>``) and a fixed ``tool`` link. URDF has no
direction-dependent Coulomb friction: the larger of Fc_pos and Fc_neg is written and both
are kept in a comment. Import uses Pinocchio's URDF parser and accepts serial chains of
1-DOF revolute, continuous and prismatic joints.
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from .errors import ValidationError

if TYPE_CHECKING:
    from .actuators import Actuator
    from .robot import Robot


def _fmt(x: float) -> str:
    return repr(float(x)) if math.isfinite(x) else ("1e10" if x > 0 else "-1e10")


def _origin(T: np.ndarray) -> str:
    xyz = " ".join(_fmt(v) for v in T[:3, 3])
    rpy = " ".join(_fmt(v) for v in pin.rpy.matrixToRpy(T[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def robot_to_urdf(robot: Robot) -> str:
    lines = [
        '<?xml version="1.0"?>',
        f"<robot name={quoteattr(robot.name)}>",
        '  <link name="base_link"/>',
    ]
    parent = "base_link"
    for i, lk in enumerate(robot.links):
        I = lk.inertia
        com = " ".join(_fmt(v) for v in lk.com)
        lines += [
            f"  <link name={quoteattr(lk.name)}>",
            "    <inertial>",
            f'      <origin xyz="{com}" rpy="0 0 0"/>',
            f'      <mass value="{_fmt(lk.mass)}"/>',
            f'      <inertia ixx="{_fmt(I[0, 0])}" ixy="{_fmt(I[0, 1])}" ixz="{_fmt(I[0, 2])}" '
            f'iyy="{_fmt(I[1, 1])}" iyz="{_fmt(I[1, 2])}" izz="{_fmt(I[2, 2])}"/>',
            "    </inertial>",
            "  </link>",
        ]
        T = robot.base @ lk.placement if i == 0 else lk.placement
        fc = max(lk.Fc_pos, lk.Fc_neg)
        jtype = "revolute" if lk.joint_type == "revolute" else "prismatic"
        lines += [
            f'  <joint name={quoteattr(lk.name + "_joint")} type="{jtype}">',
            f"    <parent link={quoteattr(parent)}/>",
            f"    <child link={quoteattr(lk.name)}/>",
            f"    {_origin(T)}",
            f'    <axis xyz="{" ".join(_fmt(v) for v in lk.axis)}"/>',
            f'    <limit lower="{_fmt(lk.q_min)}" upper="{_fmt(lk.q_max)}" '
            f'velocity="{_fmt(lk.qd_max)}" effort="{_fmt(lk.tau_max)}"/>',
            f'    <dynamics damping="{_fmt(lk.Fv)}" friction="{_fmt(fc)}"/>',
            f"    <!-- armbench: Fc_pos={lk.Fc_pos!r} Fc_neg={lk.Fc_neg!r} -->",
            "  </joint>",
        ]
        parent = lk.name
    tool = robot._tool_in_joint
    lines.append('  <link name="tool">')
    if robot.payload is not None:
        m, c, I = robot.payload
        lines += [
            "    <inertial>",
            f'      <origin xyz="{" ".join(_fmt(v) for v in c)}" rpy="0 0 0"/>',
            f'      <mass value="{_fmt(m)}"/>',
            f'      <inertia ixx="{_fmt(I[0, 0])}" ixy="{_fmt(I[0, 1])}" ixz="{_fmt(I[0, 2])}" '
            f'iyy="{_fmt(I[1, 1])}" iyz="{_fmt(I[1, 2])}" izz="{_fmt(I[2, 2])}"/>',
            "    </inertial>",
        ]
    lines += [
        "  </link>",
        '  <joint name="tool_joint" type="fixed">',
        f"    <parent link={quoteattr(parent)}/>",
        '    <child link="tool"/>',
        f"    {_origin(tool)}",
        "  </joint>",
        "</robot>",
        "",
    ]
    return "\n".join(lines)


_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _axis(jm: pin.JointModel, short: str) -> tuple[float, ...]:
    """Joint axis: from the name of an axis-aligned joint model, else from the concrete
    (unaligned) model, which the generic JointModel wrapper does not expose."""
    if short[-1] in _AXES and len(short) in (12, 14):  # JointModelRZ, JointModelRUBZ
        return _AXES[short[-1]]
    return tuple(float(v) for v in jm.extract().axis)


def robot_from_urdf(
    path: str | os.PathLike[str],
    *,
    actuators: list[Actuator | None] | None = None,
    tool_frame: str | None = None,
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81),
    name: str | None = None,
) -> Robot:
    """Read a serial-chain URDF into an armbench Robot.

    ``tool_frame`` names the frame taken as the tool (default: a frame called "tool", else
    the last frame attached to the last joint). ``actuators`` may add one Actuator (or
    None) per joint. Raises ValidationError when the file is missing, not a serial chain,
    or has joints other than revolute, continuous and prismatic.
    """
    from .robot import Link, Robot

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValidationError("urdf", f"no such file: {path}")
    try:
        model = pin.buildModelFromUrdf(path)
    except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
        raise ValidationError("urdf", f"cannot parse {path}: {exc}") from exc
    n = model.njoints - 1
    if n == 0:
        raise ValidationError("urdf", f"{path} has no movable joint")
    links = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        short = jm.shortname()
        if model.parents[j] != j - 1:
            raise ValidationError(
                "urdf",
                f"{path} is not a serial chain: joint {model.names[j]!r} hangs on "
                f"{model.names[model.parents[j]]!r}, not on the joint before it",
            )
        if jm.nv != 1:
            raise ValidationError(
                "urdf",
                f"joint {model.names[j]!r} ({short}) is not a 1-DOF revolute or prismatic joint",
            )
        if short.startswith(("JointModelRUB", "JointModelRevoluteUnbounded")):
            jtype, axis = "revolute", _AXES.get(short[-1], None)
            if axis is None:
                axis = _axis(jm, short)
            idx_q = model.idx_qs[j]
            lo, hi = -math.inf, math.inf
            del idx_q
        elif short.startswith(("JointModelR", "JointModelRevolute")):
            jtype = "revolute"
            axis = _axis(jm, short)
            lo, hi = (
                float(model.lowerPositionLimit[model.idx_qs[j]]),
                float(model.upperPositionLimit[model.idx_qs[j]]),
            )
        elif short.startswith(("JointModelP", "JointModelPrismatic")):
            jtype = "prismatic"
            axis = _axis(jm, short)
            lo, hi = (
                float(model.lowerPositionLimit[model.idx_qs[j]]),
                float(model.upperPositionLimit[model.idx_qs[j]]),
            )
        else:
            raise ValidationError("urdf", f"joint {model.names[j]!r} has unsupported type {short}")
        if not lo < hi:  # URDF without limits
            lo, hi = -math.inf, math.inf
        iv = model.idx_vs[j]
        inertia = model.inertias[j]
        act = None if actuators is None else actuators[j - 1]
        vel = float(model.velocityLimit[iv])
        eff = float(model.effortLimit[iv])
        links.append(
            Link(
                name=model.names[j].removesuffix("_joint"),
                joint_type=jtype,  # type: ignore[arg-type]
                placement=model.jointPlacements[j].homogeneous,
                axis=np.array(axis),
                mass=float(inertia.mass),
                com=np.array(inertia.lever),
                inertia=np.array(inertia.inertia),
                q_min=lo,
                q_max=hi,
                qd_max=vel if vel > 0 else 1e3,
                tau_max=eff if eff > 0 else 1e3,
                Fv=float(model.damping[iv]),
                Fc_pos=float(model.friction[iv]),
                Fc_neg=float(model.friction[iv]),
                actuator=act,
                index=j - 1,
            )
        )
    if actuators is not None and len(actuators) != n:
        raise ValidationError("actuators", f"need one entry per joint ({n}), got {len(actuators)}")
    tool = np.eye(4)
    frames = [f for f in model.frames if f.parentJoint == n and f.name != model.names[n]]
    pick = [f for f in frames if f.name == (tool_frame or "tool")]
    if tool_frame is not None and not pick:
        raise ValidationError("tool_frame", f"no frame {tool_frame!r} on the last joint of {path}")
    if pick:
        tool = pick[0].placement.homogeneous
    elif frames:
        tool = frames[-1].placement.homogeneous
    return Robot(name or model.name, links, gravity=gravity, tool=tool)
