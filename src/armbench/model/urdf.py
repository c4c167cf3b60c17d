"""URDF export and import for serial chains.

Export (:func:`robot_to_urdf`) writes a ``world`` link welded to ``base_link`` (so Drake
and Gazebo parse a fixed base, not a floating one), one URDF ``<link>`` per armbench link
(inertial at the centre of mass, in joint-frame axes), one ``<joint>`` per joint (origin =
the joint placement, axis, limits, ``<dynamics damping friction>``) and a fixed ``tool``
link. What URDF cannot carry is written as documented extension elements, which standard
parsers ignore (see :func:`robot_to_urdf` for the list and what is lost).

Import (:func:`robot_from_urdf`) uses Pinocchio's URDF parser and accepts serial chains of
1-DOF revolute, continuous and prismatic joints; joints that branch off the chain (a
hand's fingers) can be locked with ``fixed_joints``.
"""

from __future__ import annotations

import math
import os
from typing import TYPE_CHECKING, Any
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from armbench.util.errors import ValidationError

if TYPE_CHECKING:
    from armbench.model.actuators import Actuator
    from armbench.model.robot import Robot


def _fmt(x: float) -> str:
    return repr(float(x)) if math.isfinite(x) else ("1e10" if x > 0 else "-1e10")


def _origin(T: np.ndarray) -> str:
    xyz = " ".join(_fmt(v) for v in T[:3, 3])
    rpy = " ".join(_fmt(v) for v in pin.rpy.matrixToRpy(T[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


ARMBENCH_XMLNS = "https://github.com/armbench/armbench/urdf"


def _rotor_elements(lk: Any) -> list[str]:
    """The extension elements of one joint's actuator (empty without one)."""
    a = lk.actuator
    if a is None:
        return []
    m = a.motor
    return [
        # what the plant adds to this joint (armbench.model.terms): reflected rotor inertia
        # N^2 Jm (MuJoCo dof_armature, Pinocchio model.armature) and rotor damping N^2 Bm
        f'    <armbench:rotor armature="{_fmt(a.reflected_inertia)}" '
        f'damping="{_fmt(a.reflected_damping)}" gear_ratio="{_fmt(a.ratio)}"/>',
        f'    <armbench:motor name={quoteattr(m.name or "")} Kt="{_fmt(m.Kt)}" '
        f'Ke="{_fmt(m.Ke)}" R="{_fmt(m.R)}" L="{_fmt(m.L)}" Jm="{_fmt(m.Jm)}" '
        f'Bm="{_fmt(m.Bm)}" V_max="{_fmt(m.V_max)}" I_max="{_fmt(m.I_max)}"/>',
    ]


def robot_to_urdf(robot: Robot) -> str:
    """The arm as URDF text (:meth:`armbench.model.robot.Robot.to_urdf`).

    Standard URDF carries: a ``world`` link with ``base_link`` welded to it (a fixed base
    in Drake and Gazebo), the links' inertials, the joints (placement, axis, limits,
    ``<dynamics>``) and the tool frame. ``<dynamics damping>`` is the joint's whole
    viscous damping, ``Fv + N^2 Bm`` (joint friction plus the rotor damping the plant
    adds, :func:`armbench.model.terms.rotor_damping`), so an engine that reads the URDF alone
    gets it; ``friction`` is the larger of ``Fc_pos``, ``Fc_neg`` (URDF has no
    direction-dependent Coulomb friction).

    Not carried by URDF, so written as extension elements in the ``armbench:`` namespace
    (``xmlns:armbench`` = :data:`ARMBENCH_XMLNS`; Pinocchio, MuJoCo, Drake and ROS parsers
    ignore them):

    * ``<armbench:rotor armature damping gear_ratio>`` per motorised joint: the reflected
      rotor inertia ``N^2 Jm`` [kg m^2] and damping ``N^2 Bm`` [N m s/rad]. An engine
      given the URDF alone misses the armature (on the SCORBOT that is a drift of about
      1e-3 rad against armbench): set it yourself (MuJoCo ``model.dof_armature``,
      Pinocchio ``model.armature``, Drake ``drake:rotor_inertia``), e.g. from
      ``robot.reflected_inertia``;
    * ``<armbench:motor ...>``: the DC motor (Kt, Ke, R, L, Jm, Bm, V_max, I_max); the
      voltage drive, current limits and encoders exist only in armbench;
    * ``<armbench:friction Fv Fc_pos Fc_neg/>``: the joint friction as armbench has it;
    * ``<armbench:gravity xyz/>``: gravity is an engine setting, not part of URDF. Carry
      ``robot.gravity_acc`` yourself: MuJoCo ``model.opt.gravity[:] = g``, Pinocchio
      ``model.gravity.linear = g``, Drake
      ``plant.mutable_gravity_field().set_gravity_vector(g)``, PyBullet
      ``setGravity(*g)``.

    :func:`robot_from_urdf` reads the standard part back (``damping`` as ``Fv``, so pass
    the actuators separately, not both).
    """
    g = " ".join(_fmt(v) for v in robot.gravity_acc)
    lines = [
        '<?xml version="1.0"?>',
        f"<robot name={quoteattr(robot.name)} xmlns:armbench={quoteattr(ARMBENCH_XMLNS)}>",
        "  <!-- Written by armbench (Robot.to_urdf). Gravity is not part of URDF: set it in",
        f"       the engine to [{g}] m/s^2. armbench:* elements carry the rotor and motor",
        "       terms URDF has no place for (see armbench.model.urdf.robot_to_urdf). -->",
        f'  <armbench:gravity xyz="{g}"/>',
        '  <link name="world"/>',
        '  <joint name="world_joint" type="fixed">',
        '    <parent link="world"/>',
        '    <child link="base_link"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>',
        "  </joint>",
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
        damping = lk.Fv + (0.0 if lk.actuator is None else lk.actuator.reflected_damping)
        jtype = "revolute" if lk.joint_type == "revolute" else "prismatic"
        lines += [
            f'  <joint name={quoteattr(lk.name + "_joint")} type="{jtype}">',
            f"    <parent link={quoteattr(parent)}/>",
            f"    <child link={quoteattr(lk.name)}/>",
            f"    {_origin(T)}",
            f'    <axis xyz="{" ".join(_fmt(v) for v in lk.axis)}"/>',
            f'    <limit lower="{_fmt(lk.q_min)}" upper="{_fmt(lk.q_max)}" '
            f'velocity="{_fmt(lk.qd_max)}" effort="{_fmt(lk.tau_max)}"/>',
            f'    <dynamics damping="{_fmt(damping)}" friction="{_fmt(fc)}"/>',
            f'    <armbench:friction Fv="{_fmt(lk.Fv)}" Fc_pos="{_fmt(lk.Fc_pos)}" '
            f'Fc_neg="{_fmt(lk.Fc_neg)}"/>',
            *_rotor_elements(lk),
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


def _armbench_friction(path: str) -> dict[str, tuple[float, float, float]]:
    """joint name -> (Fv, Fc_pos, Fc_neg) from the ``armbench:friction`` elements that
    :func:`robot_to_urdf` writes (empty for any other file)."""
    import xml.etree.ElementTree as ET

    with open(path, encoding="utf-8", errors="replace") as f:
        text = f.read()
    if "armbench:friction" not in text:
        return {}
    out = {}
    for jt in ET.fromstring(text).iter("joint"):
        fr = jt.find(f"{{{ARMBENCH_XMLNS}}}friction")
        if fr is not None:
            out[jt.get("name", "")] = tuple(
                float(fr.get(k, "0")) for k in ("Fv", "Fc_pos", "Fc_neg")
            )
    return out  # type: ignore[return-value]


def _lock_joints(model: Any, fixed: list[str] | tuple[str, ...], path: str) -> Any:
    """``model`` with the joints named in ``fixed`` locked at their neutral position."""
    if isinstance(fixed, str):
        fixed = [fixed]
    movable = list(model.names)[1:]
    ids = []
    for jn in fixed:
        if not isinstance(jn, str) or jn not in movable:
            raise ValidationError(
                "fixed_joints", f"no movable joint {jn!r} in {path}; joints: {', '.join(movable)}"
            )
        ids.append(model.getJointId(jn))
    return pin.buildReducedModel(model, sorted(set(ids)), pin.neutral(model))


def _branch_joints(model: Any) -> list[str]:
    """The joints to lock to make a tree a chain: below the first joint with more than
    one child, every subtree but the deepest (all of them when the deepest is not
    unique, as for a hand's two fingers)."""
    children: dict[int, list[int]] = {}
    for j in range(1, model.njoints):
        children.setdefault(int(model.parents[j]), []).append(j)

    def subtree(j: int) -> list[int]:
        out = [j]
        for c in children.get(j, []):
            out += subtree(c)
        return out

    def depth(j: int) -> int:
        return 1 + max((depth(c) for c in children.get(j, [])), default=0)

    fork = next((p for p in sorted(children) if len(children[p]) > 1), None)
    if fork is None:
        return []
    kids = children[fork]
    deepest = max(depth(c) for c in kids)
    keep = [c for c in kids if depth(c) == deepest]
    lock = [c for c in kids if len(keep) > 1 or c not in keep]
    return [model.names[j] for c in lock for j in subtree(c)]


# --------------------------------------------------------------------------- parsing

# the URDF attributes that hold numbers, checked finite before Pinocchio reads them (it
# reads mass="nan" as 0, so the error would say "got 0.0")
_NUMERIC = {
    "mass": ("value",),
    "inertia": ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"),
    "origin": ("xyz", "rpy"),
    "axis": ("xyz",),
    "limit": ("lower", "upper", "velocity", "effort"),
    "dynamics": ("damping", "friction"),
}


def _check_numbers(path: str) -> None:
    """ValidationError naming the file, the line and the element when the file is not
    XML or a number attribute of a link or joint is not a finite number."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise ValidationError("urdf", f"cannot parse {path}: not valid XML ({e})") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ValidationError("urdf", f"cannot read {path}: {e}") from None
    if root.tag != "robot":
        raise ValidationError("urdf", f"{path} is not a URDF file (its root is <{root.tag}>)")
    for part in ("link", "joint"):
        for el in root.iter(part):
            who = f"{part} {el.get('name')!r}"
            for sub in el.iter():
                for attr in _NUMERIC.get(sub.tag, ()):
                    text = sub.get(attr)
                    if text is None:
                        continue
                    try:
                        values = [float(x) for x in text.split()]
                    except ValueError:
                        values = [math.nan]
                        bad = repr(text)
                    else:
                        bad = text
                    if not all(math.isfinite(v) for v in values):
                        raise ValidationError(
                            "urdf",
                            f"{path}: <{sub.tag} {attr}> of {who} must be finite numbers, "
                            f"got {bad}",
                        )


def parse_model(path: str) -> pin.Model:
    """Pinocchio's model of the URDF file at ``path``, or ValidationError naming the file.

    The file is first checked as XML with finite numbers (:func:`_check_numbers`); the
    parser's own C++ diagnostics (``Error: Error=XML_ERROR_...``), which it prints on the
    process's standard error (file descriptor 2, past ``sys.stderr``), are captured
    around the call and folded into the one error message instead of leaking before it.
    """
    import sys
    import tempfile

    _check_numbers(path)
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as cap:
        os.dup2(cap.fileno(), 2)
        try:
            model = pin.buildModelFromUrdf(path)
            exc: Exception | None = None
        except Exception as e:  # pinocchio raises plain RuntimeError/ValueError
            exc = e
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        cap.seek(0)
        lines = cap.read().decode("utf-8", "replace").splitlines()
    # "Error:   No name given for the link." then "at line 507 in .../link.cpp": the first
    said = "; ".join(
        " ".join(ln.split()[1:]) for ln in lines if ln.strip().startswith("Error:")
    ) or " ".join(" ".join(lines).split())
    if exc is not None:
        extra = f" (parser: {said})" if said else ""
        raise ValidationError("urdf", f"cannot parse {path}: {exc}{extra}") from exc
    return model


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
    fixed_joints: list[str] | tuple[str, ...] = (),
) -> Robot:
    """Read a serial-chain URDF into an armbench Robot.

    ``tool_frame`` names the frame taken as the tool (default: a frame called "tool", else
    the last frame attached to the last joint). ``actuators`` may add one Actuator (or
    None) per joint. ``fixed_joints`` names joints to lock at zero before the chain is
    read (Pinocchio's ``buildReducedModel``: the locked links' inertia is merged into their
    parent), for joints that branch off the chain such as a hand's fingers. Raises
    ValidationError when the file is missing, not a serial chain (the message names the
    joints to lock), or has joints other than revolute, continuous and prismatic.
    """
    from armbench.model.robot import Link, Robot

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValidationError("urdf", f"no such file: {path}")
    model = parse_model(path)
    if fixed_joints:
        model = _lock_joints(model, fixed_joints, path)
    own = _armbench_friction(path)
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
                f"{model.names[model.parents[j]]!r}, not on the joint before it; lock the "
                f"branch with from_urdf(..., fixed_joints={_branch_joints(model)!r}) "
                "(in a scenario file: fixed_joints = [...] in [robot])",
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
                # a file armbench wrote has the joint friction on its own (its damping
                # includes the rotor's); any other file: URDF's damping and friction
                Fv=own.get(model.names[j], (float(model.damping[iv]),) * 3)[0],
                Fc_pos=own.get(model.names[j], (0.0, float(model.friction[iv])))[1],
                Fc_neg=own.get(model.names[j], (0.0, 0.0, float(model.friction[iv])))[2],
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
