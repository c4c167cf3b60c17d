"""The built-in arms, and URDF import.

``names()`` lists them, ``load(name)`` builds one (a fresh immutable Robot), ``catalog()``
lists them with their joint layout and one-line description without building any (the
command line's ``armbench robots``), ``from_urdf`` reads a serial chain from a URDF file and
``to_urdf`` writes an arm as one (:mod:`armbench.model.urdf`: the armbench extension
elements for motors, rotors, friction and gravity are read back, so the round trip keeps
the arm).
Each arm's module documents where every number comes from.

The arms are one :class:`armbench.util.registry.Registry` (``REGISTRY``): the built-ins
registered lazily by module path (nothing built or imported to list them), an outside
package's arm by :func:`register`, called from a module that the package names in the
entry-point group ``armbench.robots``. An arm's plant presets are its module's
``PLANT_PRESETS`` (:func:`plant_preset`), a registered arm's included.
"""

from __future__ import annotations

import ast
import os
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

from armbench.util.errors import ValidationError
from armbench.util.registry import Registry

if TYPE_CHECKING:
    from armbench.model.actuators import Actuator
    from armbench.model.robot import Robot

__all__ = [
    "REGISTRY",
    "register",
    "names",
    "load",
    "catalog",
    "from_urdf",
    "to_urdf",
    "describe",
    "plant_preset",
    "plant_presets",
    "check_preset",
]


class _Entry(NamedTuple):
    module: str  # the module of this package that defines build() -> Robot
    joints: str  # joint types, R (revolute) or P (prismatic), base to tool
    motors: bool  # a motor model on every joint (voltage drive possible)


# A new arm is one module and one line here. The layout is written down so that listing
# the arms builds none (no Pinocchio import); tests/test_first_hour.py checks each line
# against the arm that load() builds.
_BUILT_IN = {
    "scorbot-er-v-plus": _Entry("scorbot", "RRR", True),
    "planar-2link": _Entry("planar2", "RR", False),
    "stanford": _Entry("stanford", "RRP", True),
    "puma560": _Entry("puma560", "RRRRRR", True),
    "one-link": _Entry("onelink", "R", False),
    "cartesian-2": _Entry("cartesian2", "PP", False),
}

#: arm name -> its module (anything with ``build(**options) -> Robot`` and, optionally,
#: ``PLANT_PRESETS``); the built-ins lazily by module path, an outside package's through
#: :func:`register` from a module named by the entry-point group "armbench.robots"
REGISTRY: Registry[Any] = Registry("robot", "armbench.robots", listed="built-in")
for _name, _e in _BUILT_IN.items():
    REGISTRY.register_lazy(_name, f"{__name__}.{_e.module}")


def register(name: str, module: Any) -> None:
    """Make ``name`` an arm: ``module`` (a module or its dotted path; anything with
    ``build(**options) -> Robot``) builds it, and its ``PLANT_PRESETS`` (name -> function
    returning :class:`armbench.sim.plant.PlantOptions` keyword arguments), if any, are the
    arm's plant presets. A name taken by another module is refused."""
    if isinstance(module, str):
        REGISTRY.register_lazy(name, module)
    else:
        REGISTRY.register(name, module, field="robot")


def names() -> list[str]:
    """Names of the arms: the built-in ones, then any registered (:func:`register`)."""
    return REGISTRY.names()


def load(name: str, **options: Any) -> Robot:
    """Build the arm ``name`` (see :func:`names`)."""
    return _arm_module(name).build(**options)


def _arm_module(name: str) -> Any:
    return REGISTRY.get(name)


def plant_presets() -> list[str]:
    """Every arm's named plant presets, as ``"<arm>/<preset>"`` (each arm's module lists
    its own in ``PLANT_PRESETS``)."""
    out = []
    for name in names():
        presets = getattr(_arm_module(name), "PLANT_PRESETS", {})
        out += [f"{name}/{p}" for p in presets]
    return sorted(out)


def plant_preset(name: str) -> dict[str, Any]:
    """The plant settings of preset ``"<arm>/<preset>"`` (e.g.
    ``"scorbot-er-v-plus/realistic"``): keyword arguments of
    :class:`armbench.sim.plant.PlantOptions`, as the arm's module defines them."""
    arm, _, preset = str(name).partition("/")
    module = REGISTRY.find(arm)
    presets = getattr(module, "PLANT_PRESETS", {}) if module is not None else {}
    if preset not in presets:
        raise ValidationError(
            "plant.preset", f"unknown preset {name!r}; known: {', '.join(plant_presets())}"
        )
    return dict(presets[preset]())


def check_preset(preset: str | None, robot: Robot, field: str = "plant.preset") -> None:
    """A plant preset (:func:`plant_preset`) is the realistic plant of the arm it names
    (its stiffness, backlash and friction per joint, measured on that arm): on another arm
    it is refused, naming ``field``, the two arms and this arm's own presets."""
    if preset is None:
        return
    arm = str(preset).partition("/")[0]
    if arm == robot.name:
        return
    own = [p for p in plant_presets() if p.partition("/")[0] == robot.name]
    mine = f"its presets: {', '.join(own)}" if own else f"{robot.name!r} has no preset"
    joints = f"{robot.n} joint{'s' if robot.n != 1 else ''}"
    raise ValidationError(
        field,
        f"{preset!r} is a plant of the arm {arm!r}, not of {robot.name!r} ({joints}): a "
        f"preset holds the measured joints of the arm it names ({mine})",
    )


@cache
def _module_summary(module: str) -> str:
    """The first paragraph of a module's docstring, read from its source (no import)."""
    path = Path(__file__).with_name(f"{module}.py")
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
    return " ".join(doc.strip().split("\n\n")[0].split())


def catalog() -> list[dict[str, Any]]:
    """The arms as plain data: ``name``, ``n`` (joints), ``joints`` ("RRP": revolute or
    prismatic, base to tool), ``motors`` (a motor model on every joint) and ``summary``
    (the first paragraph of the arm's module docstring, which is also the first paragraph
    of ``Robot.doc``). A built-in arm is listed without building it; a registered one
    (:func:`register`) is built."""
    out = []
    for name in names():
        e = _BUILT_IN.get(name)
        if e is not None:  # the name is the built-in's: a registry holds no name twice
            joints, motors, text = e.joints, e.motors, _module_summary(e.module)
        else:
            rb = load(name)
            joints = "".join("R" if t == "revolute" else "P" for t in rb.joint_types)
            motors, text = rb.has_motors, " ".join(rb.doc.strip().split("\n\n")[0].split())
        out.append(
            {"name": name, "n": len(joints), "joints": joints, "motors": motors, "summary": text}
        )
    return out


def from_urdf(
    path: str | os.PathLike[str],
    *,
    actuators: Sequence[Actuator | None] | None = None,
    tool_frame: str | None = None,
    gravity: Sequence[float] | None = None,
    name: str | None = None,
    fixed_joints: list[str] | tuple[str, ...] = (),
) -> Robot:
    """Read a serial-chain URDF into a Robot (:func:`armbench.model.urdf.robot_from_urdf`).

    A file written by :func:`to_urdf` gives back the same arm: its actuators, friction
    and gravity are read from the ``armbench:`` elements. ``actuators`` (one per joint,
    or None) and ``gravity`` given here replace the file's (default gravity: the file's,
    else (0, 0, -9.81)). ``fixed_joints`` names joints to lock at zero (a hand's finger
    joints that branch off the chain, e.g. ``["panda_finger_joint1",
    "panda_finger_joint2"]`` for the Panda): they become fixed joints, their links' mass
    stays on the chain.
    """
    from armbench.model.urdf import robot_from_urdf

    return robot_from_urdf(
        path,
        actuators=actuators,
        tool_frame=tool_frame,
        gravity=gravity,
        name=name,
        fixed_joints=fixed_joints,
    )


def to_urdf(robot: Robot, path: str | os.PathLike[str] | None = None) -> str:
    """The arm as URDF text, also written to ``path`` when given
    (:func:`armbench.model.urdf.robot_to_urdf`, which lists what the file carries):
    :func:`from_urdf` reads it back as the same arm."""
    from armbench.model.urdf import robot_to_urdf

    return robot_to_urdf(robot, path)


def describe(robot: Robot) -> dict[str, Any]:
    """A plain-data summary of an arm: joints, links, motors, limits, sources."""
    links = []
    for lk in robot.links:
        entry: dict[str, Any] = {
            "name": lk.name,
            "joint": lk.joint_type,
            "mass_kg": lk.mass,
            "com_m": lk.com.tolist(),
            "inertia_kgm2": lk.inertia.tolist(),
            "q_range": [lk.q_min, lk.q_max],
            "qd_max": lk.qd_max,
            "tau_max": lk.tau_max,
            "Fv": lk.Fv,
            "Fc": [lk.Fc_pos, lk.Fc_neg],
        }
        if lk.actuator is not None:
            a = lk.actuator
            entry["actuator"] = {
                "motor": a.motor.name,
                "Kt": a.motor.Kt,
                "Ke": a.motor.Ke,
                "R": a.motor.R,
                "L": a.motor.L,
                "Jm": a.motor.Jm,
                "Bm": a.motor.Bm,
                "V_max": a.motor.V_max,
                "I_max": a.motor.I_max,
                "gear_ratio": a.gear_ratio,
                "belt_ratio": a.belt_ratio,
                "encoder_counts": a.encoder_counts,
            }
        links.append(entry)
    return {
        "name": robot.name,
        "n": robot.n,
        "gravity": robot.gravity_acc.tolist(),
        "links": links,
        "source": robot.doc,
    }
