"""URDF export and import for serial chains: the one writer and the one reader.

Export (:func:`robot_to_urdf`) writes a ``world`` link welded to ``base_link`` (so Drake
and Gazebo parse a fixed base, not a floating one), one URDF ``<link>`` per armbench link
(inertial at the centre of mass, in joint-frame axes), one ``<joint>`` per joint (origin =
the joint placement, axis, limits, ``<dynamics damping friction>``) and a fixed ``tool``
link. What URDF cannot carry (the motors, the rotors, armbench's friction, gravity) is
written as extension elements in the ``armbench:`` namespace, which standard parsers
ignore; :data:`ELEMENTS` is the one table of them that both directions use.

Import (:func:`robot_from_urdf`) uses Pinocchio's URDF parser and accepts serial chains of
1-DOF revolute, continuous and prismatic joints; joints that branch off the chain (a
hand's fingers) can be locked with ``fixed_joints``. It reads the ``armbench:`` elements
back, so ``robot_from_urdf`` of ``robot_to_urdf(robot)`` is the same arm: actuators
(every motor and rotor constant, the encoder counts), friction, gravity, masses,
inertias and limits.

This module reads a :class:`~armbench.model.robot.Robot` through its public attributes
only, and ``robot.py`` does not import it (no import cycle): the writer is
:func:`robot_to_urdf` (``armbench.robots.to_urdf``), not a Robot method.
"""

from __future__ import annotations

import dataclasses
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple
from xml.sax.saxutils import quoteattr

import numpy as np
import pinocchio as pin

from armbench.model.actuators import Actuator, DCMotor
from armbench.model.robot import Link, Robot
from armbench.util.errors import ValidationError

ARMBENCH_XMLNS = "https://github.com/armbench/armbench/urdf"

# URDF needs a number where armbench allows an infinite limit: written as +-BIG, and a
# limit at or beyond BIG reads back as infinite
BIG = 1e10


def _fmt(x: float) -> str:
    return repr(float(x)) if math.isfinite(x) else (repr(BIG) if x > 0 else repr(-BIG))


def _unbig(x: float) -> float:
    return math.copysign(math.inf, x) if abs(x) >= BIG else x


def _origin(T: np.ndarray) -> str:
    xyz = " ".join(_fmt(v) for v in T[:3, 3])
    rpy = " ".join(_fmt(v) for v in pin.rpy.matrixToRpy(T[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


# --------------------------------------------------------------------------- armbench: elements


class Attr(NamedTuple):
    """One attribute of an ``armbench:`` element.

    kind: "number" (a finite float), "count" (a whole number), "flag" (true or false),
    "text" or "vector" (three finite numbers); required: a file without it is refused
    (else the class default applies); minimum: "", ">= 0" or "> 0", checked on reading
    where no armbench class checks the value itself; derived: written for other engines
    from the other attributes and checked against them on reading (it sets nothing)."""

    name: str
    kind: str = "number"
    required: bool = True
    minimum: str = ""
    derived: bool = False


class Element(NamedTuple):
    """One ``armbench:`` extension element: its tag, where it sits ("robot": a child of
    ``<robot>``; "joint": a child of the joint's ``<joint>``), its attributes in the
    order written, and ``values(obj)``: what to write for the robot (scope "robot") or
    the link (scope "joint"), one entry per attribute, or None for no element."""

    tag: str
    scope: str
    attrs: tuple[Attr, ...]
    values: Callable[[Any], dict[str, Any] | None]


def _fields(cls: type, skip: tuple[str, ...] = ()) -> tuple[Attr, ...]:
    """The attributes for a dataclass's fields: a field with a default is optional."""
    out = []
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        t = str(f.type)
        kind = {"str": "text", "int": "count", "bool": "flag"}.get(t, "number")
        has_default = f.default is not dataclasses.MISSING
        out.append(Attr(f.name, kind, required=not has_default))
    return tuple(out)


_MOTOR = _fields(DCMotor)  # every DCMotor constant, and its name
_ACTUATOR = _fields(Actuator, skip=("motor",))  # ratios, encoder counts, tachometer


def _rotor_values(lk: Link) -> dict[str, Any] | None:
    a = lk.actuator
    if a is None:
        return None
    return {
        # what the plant adds to this joint (armbench.model.terms): reflected rotor inertia
        # N^2 Jm (MuJoCo dof_armature, Pinocchio model.armature), rotor damping N^2 Bm
        "armature": a.reflected_inertia,
        "damping": a.reflected_damping,
        **{at.name: getattr(a, at.name) for at in _ACTUATOR},
    }


def _motor_values(lk: Link) -> dict[str, Any] | None:
    m = None if lk.actuator is None else lk.actuator.motor
    return None if m is None else {at.name: getattr(m, at.name) for at in _MOTOR}


ELEMENTS: tuple[Element, ...] = (
    Element("gravity", "robot", (Attr("xyz", "vector"),), lambda r: {"xyz": r.gravity_acc}),
    Element(
        "coulomb",
        "robot",
        (Attr("velocity", minimum="> 0"),),
        lambda r: {"velocity": r.coulomb_velocity},
    ),
    Element(
        "friction",
        "joint",
        tuple(Attr(f, minimum=">= 0") for f in ("Fv", "Fc_pos", "Fc_neg")),
        lambda lk: {"Fv": lk.Fv, "Fc_pos": lk.Fc_pos, "Fc_neg": lk.Fc_neg},
    ),
    Element(
        "rotor",
        "joint",
        (
            Attr("armature", required=False, derived=True),
            Attr("damping", required=False, derived=True),
            *_ACTUATOR,
        ),
        _rotor_values,
    ),
    Element("motor", "joint", _MOTOR, _motor_values),
)
_BY_TAG = {el.tag: el for el in ELEMENTS}


def _attr_text(a: Attr, v: Any) -> str:
    if a.kind == "vector":
        return " ".join(_fmt(x) for x in v)
    if a.kind == "count":
        return str(int(v))
    if a.kind == "text":
        return str(v)
    if a.kind == "flag":
        return "true" if v else "false"
    return _fmt(v)


def _write_elements(scope: str, obj: Any, indent: str) -> list[str]:
    """The ``armbench:`` elements of one robot or link, in table order."""
    lines = []
    for el in ELEMENTS:
        if el.scope != scope:
            continue
        values = el.values(obj)
        if values is None:
            continue
        assert set(values) == {a.name for a in el.attrs}, el.tag  # the table is the format
        attrs = " ".join(f"{a.name}={quoteattr(_attr_text(a, values[a.name]))}" for a in el.attrs)
        lines.append(f"{indent}<armbench:{el.tag} {attrs}/>")
    return lines


def _parse_attr(a: Attr, text: str, what: str) -> Any:
    """The value of attribute ``a`` written as ``text``, or ValidationError naming it."""
    if a.kind == "text":
        return text
    if a.kind == "flag":
        if text.strip().lower() not in ("true", "false", "1", "0"):
            raise ValidationError("urdf", f"{what} must be true or false, got {text!r}")
        return text.strip().lower() in ("true", "1")
    words = text.split()
    want = 3 if a.kind == "vector" else 1
    try:
        values = [float(w) for w in words]
    except ValueError:
        values = []
    if len(values) != want or not all(math.isfinite(v) for v in values):
        allowed = {
            "vector": "three finite numbers",
            "count": "a whole number",
            "number": "a finite number",
        }[a.kind]
        raise ValidationError("urdf", f"{what} must be {allowed}, got {text!r}")
    if a.kind == "vector":
        return tuple(values)
    v = values[0]
    if a.kind == "count" and v == int(v):
        return int(v)  # anything else goes on to the class, whose check names it
    if (a.minimum == ">= 0" and not v >= 0) or (a.minimum == "> 0" and not v > 0):
        raise ValidationError("urdf", f"{what} must be {a.minimum}, got {text}")
    return v


def _read_element(node: ET.Element, el: Element, where: str, path: str) -> dict[str, Any]:
    """The attributes of one ``armbench:`` element, checked against the table."""
    names = [a.name for a in el.attrs]
    for k in node.attrib:
        if k not in names:
            raise ValidationError(
                "urdf",
                f"{path}: <armbench:{el.tag}> of {where} has no attribute {k!r}; "
                f"allowed: {', '.join(names)}",
            )
    out = {}
    for a in el.attrs:
        text = node.get(a.name)
        what = f"{path}: <armbench:{el.tag} {a.name}> of {where}"
        if text is None:
            if a.required:
                required = ", ".join(b.name for b in el.attrs if b.required)
                raise ValidationError("urdf", f"{what} is missing (required: {required})")
            continue
        out[a.name] = _parse_attr(a, text, what)
    return out


def _tag(node: ET.Element) -> str | None:
    """The local name of an ``armbench:`` element (None for any other element)."""
    head = f"{{{ARMBENCH_XMLNS}}}"
    tag = node.tag if isinstance(node.tag, str) else ""
    return tag[len(head) :] if tag.startswith(head) else None


def read_extensions(
    root: ET.Element, path: str
) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, dict[str, Any]]]]:
    """The ``armbench:`` elements of a parsed URDF: (the robot's: tag -> attributes,
    joint name -> its: tag -> attributes), empty for a file without any. Raises
    ValidationError for an unknown element or attribute, one in the wrong place, a
    duplicate, a missing attribute or a value that is not what its kind allows."""
    seen: set[int] = set()

    def scope(parent: ET.Element, kind: str, where: str) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        known = [el.tag for el in ELEMENTS if el.scope == kind]
        for node in parent:
            tag = _tag(node)
            if tag is None:
                continue
            seen.add(id(node))
            if tag not in known:
                raise ValidationError(
                    "urdf",
                    f"{path}: unknown element <armbench:{tag}> in {where}; "
                    f"allowed there: {', '.join(f'armbench:{t}' for t in known)}",
                )
            if tag in out:
                raise ValidationError("urdf", f"{path}: {where} has more than one <armbench:{tag}>")
            out[tag] = _read_element(node, _BY_TAG[tag], where, path)
        return out

    robot = scope(root, "robot", f"<robot {root.get('name', '')!r}>")
    joints = {}
    for jt in root.iter("joint"):
        name = jt.get("name", "")
        joints[name] = scope(jt, "joint", f"joint {name!r}")
    parents = {id(c): p for p in root.iter() for c in p}
    for node in root.iter():
        tag = _tag(node)
        if tag is not None and id(node) not in seen:
            p = parents.get(id(node))
            inside = "the top" if p is None else f"<{p.tag}>"
            el = _BY_TAG.get(tag)
            belongs = (
                "is not an armbench element"
                if el is None
                else "belongs in <robot>"
                if el.scope == "robot"
                else "belongs in a <joint>"
            )
            raise ValidationError("urdf", f"{path}: <armbench:{tag}> in {inside} {belongs}")
    return robot, joints


def _from_class(
    cls: Callable[..., Any], kw: dict[str, Any], tag: str, where: str, path: str
) -> Any:
    """``cls(**kw)``, its ValidationError ("motor.R: must be > 0, got -1.0") restated for
    the element and attribute the value came from."""
    try:
        return cls(**kw)
    except ValidationError as e:
        attr = e.field.rsplit(".", 1)[-1]
        msg = str(e)[len(e.field) + 2 :]
        raise ValidationError("urdf", f"{path}: <armbench:{tag} {attr}> of {where} {msg}") from None


def actuator_from_elements(
    own: dict[str, dict[str, Any]], where: str, path: str
) -> Actuator | None:
    """The Actuator of one joint from its ``armbench:rotor`` and ``armbench:motor``
    (None when it has neither); the derived ``armature`` and ``damping`` must agree with
    the motor and ratios they were written from."""
    rotor, motor = own.get("rotor"), own.get("motor")
    if rotor is None and motor is None:
        return None
    if rotor is None or motor is None:
        have, need = ("rotor", "motor") if motor is None else ("motor", "rotor")
        raise ValidationError(
            "urdf",
            f"{path}: {where} has <armbench:{have}> but no <armbench:{need}>; an actuator "
            "needs both (the rotor's ratios and encoder, the motor's constants)",
        )
    m = _from_class(DCMotor, motor, "motor", where, path)
    kw = {a.name: rotor[a.name] for a in _ACTUATOR if a.name in rotor}
    act = _from_class(lambda **k: Actuator(motor=m, **k), kw, "rotor", where, path)
    for attr, value, formula in (
        ("armature", act.reflected_inertia, "N^2 Jm"),
        ("damping", act.reflected_damping, "N^2 Bm"),
    ):
        if attr in rotor and not math.isclose(rotor[attr], value, rel_tol=1e-9, abs_tol=1e-15):
            raise ValidationError(
                "urdf",
                f"{path}: <armbench:rotor {attr}> of {where} is {rotor[attr]!r}, but {formula} "
                f"from the motor's Jm, Bm and the rotor's gear_ratio x belt_ratio is "
                f"{value!r}; it is written for other engines and must agree (change Jm, Bm "
                "or the ratios instead, or leave it out)",
            )
    return act


def robot_to_urdf(robot: Robot, path: str | os.PathLike[str] | None = None) -> str:
    """The arm as URDF text; with ``path``, also written there (atomically).

    Also ``armbench.robots.to_urdf``. Opens in Pinocchio, MuJoCo, Drake, PyBullet, RViz.
    Standard URDF carries: a ``world`` link with ``base_link`` welded to it (a fixed base
    in Drake and Gazebo), the links' inertials, the joints (placement, axis, limits,
    ``<dynamics>``) and the tool frame. ``<dynamics damping>`` is the joint's whole
    viscous damping, ``Fv + N^2 Bm`` (joint friction plus the rotor damping the plant
    adds, :func:`armbench.model.terms.rotor_damping`), so an engine that reads the URDF alone
    gets it; ``friction`` is the larger of ``Fc_pos``, ``Fc_neg`` (URDF has no
    direction-dependent Coulomb friction). Infinite limits are written as +-1e10.

    Not carried by URDF, so written as extension elements in the ``armbench:`` namespace
    (``xmlns:armbench`` = :data:`ARMBENCH_XMLNS`; Pinocchio, MuJoCo, Drake and ROS parsers
    ignore them), all read back by :func:`robot_from_urdf` (table :data:`ELEMENTS`):

    * ``<armbench:gravity xyz/>`` (in ``<robot>``): gravity is an engine setting, not part
      of URDF. Another engine needs ``robot.gravity_acc`` set by hand: MuJoCo
      ``model.opt.gravity[:] = g``, Pinocchio ``model.gravity.linear = g``, Drake
      ``plant.mutable_gravity_field().set_gravity_vector(g)``, PyBullet
      ``setGravity(*g)``;
    * ``<armbench:coulomb velocity/>`` (in ``<robot>``): ``Robot.coulomb_velocity``, the
      speed that regularizes the Coulomb sign;
    * ``<armbench:friction Fv Fc_pos Fc_neg/>`` per joint: the joint friction as armbench
      has it (``<dynamics damping>`` includes the rotor's);
    * ``<armbench:rotor armature damping gear_ratio belt_ratio encoder_counts tachometer/>`` per
      motorised joint: the gear and belt stages, the encoder counts per motor turn, and
      (for other engines, checked on reading) the reflected rotor inertia ``N^2 Jm``
      [kg m^2] and damping ``N^2 Bm`` [N m s/rad]. An engine given the URDF alone misses
      the armature (on the SCORBOT a drift of about 1e-3 rad against armbench): set it
      (MuJoCo ``model.dof_armature``, Pinocchio ``model.armature``, Drake
      ``drake:rotor_inertia``), e.g. from ``robot.reflected_inertia``;
    * ``<armbench:motor name Kt Ke R L Jm Bm V_max I_max/>`` per motorised joint: every
      :class:`~armbench.model.actuators.DCMotor` constant; the voltage drive, current
      limits and encoders exist only in armbench.

    Not written: the base pose (folded into the first joint's placement), the links' own
    display frames (``Link.frame``, e.g. the DH frames; the tool pose is kept), the DH
    table, ``Robot.doc`` and the analytic IK; a payload becomes the ``tool`` link's
    inertial, which Pinocchio merges into the last link on reading.
    """
    g = " ".join(_fmt(v) for v in robot.gravity_acc)
    lines = [
        '<?xml version="1.0"?>',
        f"<robot name={quoteattr(robot.name)} xmlns:armbench={quoteattr(ARMBENCH_XMLNS)}>",
        "  <!-- Written by armbench (armbench.robots.to_urdf). Gravity is not part of URDF: set",
        f"       it in the engine to [{g}] m/s^2. armbench:* elements carry the rotor, motor,",
        "       friction and gravity terms URDF has no place for (armbench.model.urdf). -->",
        *_write_elements("robot", robot, "  "),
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
            *_write_elements("joint", lk, "    "),
            "  </joint>",
        ]
        parent = lk.name
    tool = robot.links[-1].frame @ robot.tool  # the tool in the last joint's frame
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
    text = "\n".join(lines)
    if path is not None:
        from armbench.util.atomic import atomic_write_text

        atomic_write_text(path, text)
    return text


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


def _check_file(path: str) -> ET.Element:
    """The file's parsed XML root, or ValidationError naming the file, the line and the
    element when the file is not XML, a number attribute of a link or joint is not a
    finite number, or its links and joints are not one tree (:func:`_check_tree`)."""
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
    _check_tree(root, path)
    return root


def _check_tree(root: ET.Element, path: str) -> None:
    """ValidationError naming the joints and links at fault when the file's joints do not
    join its links into one tree: a joint naming a link the file lacks, a kinematic loop
    (a link that is the child of two joints, or joints that lead round in a circle; the
    message names the joints that close it and the links round it), several root links.
    Checked before Pinocchio reads the file: it crashes on some loops and reports others
    as a missing root or ignores them."""
    links = [str(el.get("name")) for el in root.findall("link")]
    edges: list[tuple[str, str, str]] = []  # (joint, parent link, child link)
    parents: dict[str, list[tuple[str, str]]] = {}  # child link -> [(joint, parent link)]
    for el in root.findall("joint"):
        joint = str(el.get("name"))
        ends = []
        for tag in ("parent", "child"):
            end = el.find(tag)
            link = end.get("link") if end is not None else None
            if link is None:
                raise ValidationError("urdf", f"{path}: joint {joint!r} has no <{tag} link=...>")
            if link not in links:
                raise ValidationError(
                    "urdf",
                    f"{path}: joint {joint!r} names the {tag} link {link!r}, which the file "
                    "does not define",
                )
            ends.append(link)
        edges.append((joint, ends[0], ends[1]))
        parents.setdefault(ends[1], []).append((joint, ends[0]))

    def loop_error(ring: list[tuple[str, str]]) -> ValidationError:
        # ring: (link, joint to the next link), once round the loop
        names = [lk for lk, _ in ring]
        return ValidationError(
            "urdf",
            f"{path}: kinematic loop: the joints {', '.join(repr(j) for _, j in ring)} close "
            f"a loop through the links {' -> '.join([*names, names[0]])}; a URDF arm is a "
            "tree: remove one of these joints",
        )

    for child, ps in parents.items():
        if len(ps) < 2:
            continue
        # the way from the child back to its second parent without the second joint
        closing, parent = ps[1]
        came: dict[str, tuple[str, str] | None] = {child: None}  # link -> (joint, from)
        todo = [child]
        while todo and parent not in came:
            at = todo.pop(0)
            for joint, a, b in edges:
                nxt = b if at == a else a if at == b else None
                if joint != closing and nxt is not None and nxt not in came:
                    came[nxt] = (joint, at)
                    todo.append(nxt)
        if parent not in came:
            raise ValidationError(
                "urdf",
                f"{path}: link {child!r} is the child of two joints, {ps[0][0]!r} and "
                f"{closing!r}: a link hangs on one joint",
            )
        ring_links, ring_joints, at = [parent], [closing], parent
        while (step := came[at]) is not None:
            ring_joints.insert(0, step[0])
            ring_links.insert(0, step[1])
            at = step[1]
        raise loop_error(list(zip(ring_links, ring_joints, strict=True)))
    for start in links:  # joints that lead round in a circle, each link with one parent
        walk = [start]
        while walk[-1] in parents:
            up = parents[walk[-1]][0][1]
            if up in walk:
                circle = walk[walk.index(up) :][::-1]  # parent to child, ending at up
                circle = circle[-1:] + circle[:-1]  # from the first link of the file on it
                raise loop_error([(lk, parents[circle[(i + 1) % len(circle)]][0][0])
                                  for i, lk in enumerate(circle)])  # fmt: skip
            walk.append(up)
    roots = [lk for lk in links if lk not in parents]
    if len(roots) > 1:
        raise ValidationError(
            "urdf",
            f"{path}: the links {', '.join(map(repr, roots))} are each the child of no joint: "
            "a URDF arm is one tree (one root link)",
        )


def parse_model(path: str) -> pin.Model:
    """Pinocchio's model of the URDF file at ``path``, or ValidationError naming the file.

    The file is first checked as XML with finite numbers and one tree (:func:`_check_file`); the
    parser's own C++ diagnostics (``Error: Error=XML_ERROR_...``), which it prints on the
    process's standard error (file descriptor 2, past ``sys.stderr``), are captured
    around the call and folded into the one error message instead of leaking before it.
    """
    _check_file(path)
    return _pinocchio_model(path)


def _pinocchio_model(path: str) -> pin.Model:
    """``pin.buildModelFromUrdf(path)`` with its C++ diagnostics captured (see
    :func:`parse_model`)."""
    import sys
    import tempfile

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
    actuators: Sequence[Actuator | None] | None = None,
    tool_frame: str | None = None,
    gravity: Sequence[float] | None = None,
    name: str | None = None,
    fixed_joints: list[str] | tuple[str, ...] = (),
) -> Robot:
    """Read a serial-chain URDF into an armbench Robot.

    The ``armbench:`` elements that :func:`robot_to_urdf` writes are read back (table
    :data:`ELEMENTS`): per joint the actuator (``armbench:rotor`` and ``armbench:motor``)
    and the friction (``armbench:friction``; without it, URDF's ``<dynamics damping>`` is
    taken as ``Fv`` and its ``friction`` as both Coulomb levels), and the robot's gravity
    (``armbench:gravity``) and ``coulomb_velocity`` (``armbench:coulomb``). Arguments
    given override the file: ``actuators``, one Actuator (or None) per joint, replaces the
    file's; ``gravity`` (default: the file's, else (0, 0, -9.81)) replaces its gravity.

    ``tool_frame`` names the frame taken as the tool (default: a frame called "tool", else
    the last frame attached to the last joint). ``fixed_joints`` names joints to lock at
    zero before the chain is read (Pinocchio's ``buildReducedModel``: the locked links'
    inertia is merged into their parent), for joints that branch off the chain such as a
    hand's fingers. Limits at or beyond +-1e10 read as infinite. Raises ValidationError
    when the file is missing, not a serial chain (the message names the joints to lock),
    has joints other than revolute, continuous and prismatic, or a malformed
    ``armbench:`` element (the message names the element, the attribute and what is
    allowed).
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValidationError("urdf", f"no such file: {path}")
    root = _check_file(path)
    ext_robot, ext_joints = read_extensions(root, path)
    model = _pinocchio_model(path)
    if fixed_joints:
        model = _lock_joints(model, fixed_joints, path)
    n = model.njoints - 1
    if n == 0:
        raise ValidationError("urdf", f"{path} has no movable joint")
    if actuators is not None and len(actuators) != n:
        raise ValidationError("actuators", f"need one entry per joint ({n}), got {len(actuators)}")
    links = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        short = jm.shortname()
        jname = model.names[j]
        if model.parents[j] != j - 1:
            raise ValidationError(
                "urdf",
                f"{path} is not a serial chain: joint {jname!r} hangs on "
                f"{model.names[model.parents[j]]!r}, not on the joint before it; lock the "
                f"branch with from_urdf(..., fixed_joints={_branch_joints(model)!r}) "
                "(in a scenario file: fixed_joints = [...] in [robot])",
            )
        if jm.nv != 1:
            raise ValidationError(
                "urdf",
                f"joint {jname!r} ({short}) is not a 1-DOF revolute or prismatic joint",
            )
        if short.startswith(("JointModelRUB", "JointModelRevoluteUnbounded")):
            jtype = "revolute"
            axis = _AXES.get(short[-1]) or _axis(jm, short)
            lo, hi = -math.inf, math.inf
        elif short.startswith(("JointModelR", "JointModelRevolute", "JointModelP")):
            jtype = "prismatic" if short.startswith("JointModelP") else "revolute"
            axis = _axis(jm, short)
            lo = _unbig(float(model.lowerPositionLimit[model.idx_qs[j]]))
            hi = _unbig(float(model.upperPositionLimit[model.idx_qs[j]]))
        else:
            raise ValidationError("urdf", f"joint {jname!r} has unsupported type {short}")
        if lo > hi or lo == hi != 0.0:
            raise ValidationError(
                "urdf",
                f"{path}: <limit> of joint {jname!r}: lower = {lo:g}, upper = {hi:g}; need "
                "lower < upper (lower = upper = 0 reads as no limits)",
            )
        if lo == hi:  # URDF without limits (both default to 0)
            lo, hi = -math.inf, math.inf
        iv = model.idx_vs[j]
        inertia = model.inertias[j]
        own = ext_joints.get(jname, {})
        where = f"joint {jname!r}"
        act = actuator_from_elements(own, where, path) if actuators is None else actuators[j - 1]
        # a file armbench wrote has the joint friction on its own (its damping includes
        # the rotor's); any other file: URDF's damping and friction
        fr = own.get("friction") or {
            "Fv": float(model.damping[iv]),
            "Fc_pos": float(model.friction[iv]),
            "Fc_neg": float(model.friction[iv]),
        }
        vel = _unbig(float(model.velocityLimit[iv]))
        eff = _unbig(float(model.effortLimit[iv]))
        links.append(
            Link(
                name=jname.removesuffix("_joint"),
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
                Fv=fr["Fv"],
                Fc_pos=fr["Fc_pos"],
                Fc_neg=fr["Fc_neg"],
                actuator=act,
                index=j - 1,
            )
        )
    tool = np.eye(4)
    frames = [f for f in model.frames if f.parentJoint == n and f.name != model.names[n]]
    pick = [f for f in frames if f.name == (tool_frame or "tool")]
    if tool_frame is not None and not pick:
        raise ValidationError("tool_frame", f"no frame {tool_frame!r} on the last joint of {path}")
    if pick:
        tool = pick[0].placement.homogeneous
    elif frames:
        tool = frames[-1].placement.homogeneous
    kw: dict[str, Any] = {}
    if "coulomb" in ext_robot:
        kw["coulomb_velocity"] = ext_robot["coulomb"]["velocity"]
    if gravity is None:
        gravity = ext_robot.get("gravity", {}).get("xyz", (0.0, 0.0, -9.81))
    return Robot(name or model.name, links, gravity=gravity, tool=tool, **kw)
