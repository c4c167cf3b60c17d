"""The built-in arms, and URDF import.

``names()`` lists them, ``load(name)`` builds one (a fresh immutable Robot), ``from_urdf``
reads a serial chain from a URDF file. Each arm's module documents where every number
comes from.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

from ..errors import ValidationError
from ..robot import Robot
from ..urdf import robot_from_urdf as from_urdf

__all__ = ["names", "load", "from_urdf", "describe"]

# name -> module in this package that defines build() -> Robot
_REGISTRY = {
    "scorbot-er-v-plus": "scorbot",
    "planar-2link": "planar2",
    "stanford": "stanford",
    "puma560": "puma560",
    "one-link": "onelink",
    "cartesian-2": "cartesian2",
}


def _available() -> dict[str, str]:
    out = {}
    for name, mod in _REGISTRY.items():
        if importlib.util.find_spec(f"{__name__}.{mod}") is not None:
            out[name] = mod
    return out


def names() -> list[str]:
    """Names of the built-in arms."""
    return list(_available())


def load(name: str, **options: Any) -> Robot:
    """Build the built-in arm ``name`` (see :func:`names`)."""
    avail = _available()
    if name not in avail:
        raise ValidationError("robot", f"unknown robot {name!r}; built-in: {', '.join(avail)}")
    mod = importlib.import_module(f"{__name__}.{avail[name]}")
    return mod.build(**options)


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
