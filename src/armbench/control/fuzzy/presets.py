"""Published fuzzy rule bases, as data for :class:`armbench.control.fuzzy.MamdaniSystem`.

``PRESETS`` maps a name to a function returning one system per joint; the fuzzy
controller takes such a name (``FuzzyController(rule_base="scorbot-table4")``) or any
systems of its own.

``"scorbot-table4"``: the SCORBOT-ER V plus joint controllers of
the paper "Trajectory Tracking and Disturbance Rejection Performance Analysis of Classical and
Advanced Controllers for a SCORBOT Robot", Sec. 3.3 and Table 4: one Mamdani controller per joint
(base, shoulder, elbow) with inputs error e = q_d - q, "speed" and "acceleration" and the
motor voltage as output. Table 4 gives the universes and term names only; the rule base
(75 rules per joint) and the membership-function layout are designed here and documented
in docs/fuzzy-scorbot.md.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from typing import Any

import numpy as np

from armbench.control.fuzzy.engine import FuzzyVariable, MamdaniSystem, evenly_spaced_terms
from armbench.util.errors import ValidationError

__all__ = [
    "ACCELERATION_TERMS",
    "ERROR_TERMS",
    "PRESETS",
    "RULES_SCORBOT",
    "SCORBOT_RULE_TABLES",
    "SCORBOT_UNIVERSES",
    "SPEED_TERMS",
    "VOLTAGE_LIMIT",
    "VOLTAGE_TERMS",
    "preset",
    "rule_table",
    "scorbot_fuzzy_system",
    "scorbot_table4",
]

#: Universes of discourse per joint, Table 4 (error in rad, speed rad/s, acceleration rad/s^2).
SCORBOT_UNIVERSES: dict[int, dict[str, tuple[float, float]]] = {
    0: {"error": (-0.15, 0.15), "speed": (-2.0, 2.0), "acceleration": (-10.0, 10.0)},
    1: {"error": (-2.0, 2.0), "speed": (-5.0, 5.0), "acceleration": (-2.0, 2.0)},
    2: {"error": (-0.15, 0.15), "speed": (-2.0, 2.0), "acceleration": (-1.0, 1.0)},
}
#: Output universe [-19.1, 19.1] V, Table 4 (PITTMAN GM9413 supply).
VOLTAGE_LIMIT = 19.1
ERROR_TERMS = ("NB", "NS", "Z", "PS", "PB")
SPEED_TERMS = ("LVF", "LF", "S", "RF", "RVF")
ACCELERATION_TERMS = ("N", "Z", "P")
VOLTAGE_TERMS = ("LB", "LS", "Z", "RS", "RB")
_JOINT_NAMES = ("base", "shoulder", "elbow")

#: The designed rule base: for each acceleration term, rows = error NB..PB, columns = speed
#: (error rate) LVF..RVF. Entry = saturate(i_e + i_s + i_a) with levels NB..PB = -2..2,
#: LVF..RVF = -2..2, N/Z/P = -1/0/1, LB..RB = -2..2 (a fuzzy PD + D2 law, see the docs).
SCORBOT_RULE_TABLES: dict[str, tuple[tuple[str, ...], ...]] = {
    "N": (
        ("LB", "LB", "LB", "LB", "LS"),
        ("LB", "LB", "LB", "LS", "Z"),
        ("LB", "LB", "LS", "Z", "RS"),
        ("LB", "LS", "Z", "RS", "RB"),
        ("LS", "Z", "RS", "RB", "RB"),
    ),
    "Z": (
        ("LB", "LB", "LB", "LS", "Z"),
        ("LB", "LB", "LS", "Z", "RS"),
        ("LB", "LS", "Z", "RS", "RB"),
        ("LS", "Z", "RS", "RB", "RB"),
        ("Z", "RS", "RB", "RB", "RB"),
    ),
    "P": (
        ("LB", "LB", "LS", "Z", "RS"),
        ("LB", "LS", "Z", "RS", "RB"),
        ("LS", "Z", "RS", "RB", "RB"),
        ("Z", "RS", "RB", "RB", "RB"),
        ("RS", "RB", "RB", "RB", "RB"),
    ),
}


def _scorbot_rows() -> list[tuple[str, str, str, str]]:
    return [
        (e, s, a, SCORBOT_RULE_TABLES[a][ie][js])
        for ie, e in enumerate(ERROR_TERMS)
        for js, s in enumerate(SPEED_TERMS)
        for a in ACCELERATION_TERMS
    ]


#: The 75 SCORBOT rules as text, one per line (the same for the three joints).
RULES_SCORBOT: str = "\n".join(
    f"IF error IS {e} AND speed IS {s} AND acceleration IS {a} THEN voltage IS {v}"
    for e, s, a, v in _scorbot_rows()
)


def _check_joint(joint: Any) -> int:
    if isinstance(joint, bool) or not isinstance(joint, int | np.integer) or joint not in (0, 1, 2):
        raise ValidationError(
            "joint", f"must be 0 (base), 1 (shoulder) or 2 (elbow), got {joint!r}"
        )
    return int(joint)


def rule_table(joint: int) -> list[tuple[str, str, str, str]]:
    """The 75 rules of ``joint`` as rows (error, speed, acceleration, voltage).

    The rule base is shared by the joints: the per-joint universes (Table 4) do the scaling.
    """
    _check_joint(joint)
    return _scorbot_rows()


@lru_cache(maxsize=32, typed=True)  # typed: True and 1.0 are refused, not joint 1
def scorbot_fuzzy_system(
    joint: int,
    *,
    resolution: int = 401,
    defuzz: str = "centroid",
    and_op: str = "prod",
    accumulation: str = "sum",
) -> MamdaniSystem:
    """Mamdani voltage controller of SCORBOT joint 0 (base), 1 (shoulder) or 2 (elbow).

    Table 4 universes and terms; inputs error e = q_d - q [rad], speed = de/dt [rad/s],
    acceleration = d^2e/dt^2 [rad/s^2]; output motor voltage [V]; rules RULES_SCORBOT.
    Mamdani inference with min implication, max aggregation and centroid. The antecedent
    uses the product and rules sharing a consequent add up (bounded sum): with min/max
    there (``and_op="min", accumulation="max"``, the "classical" variant of Sec. 3.3) the
    output dips by up to 1.25 V where the rule table saturates, so it is not monotone in
    the error; see docs/fuzzy-scorbot.md. The default resolution 401 puts the output
    breakpoints (multiples of 9.55 V) on grid nodes. Systems are immutable and cached:
    equal arguments return the same object.
    """
    u = SCORBOT_UNIVERSES[_check_joint(joint)]
    inputs = [
        FuzzyVariable("error", u["error"], evenly_spaced_terms(ERROR_TERMS, u["error"])),
        FuzzyVariable("speed", u["speed"], evenly_spaced_terms(SPEED_TERMS, u["speed"])),
        FuzzyVariable(
            "acceleration",
            u["acceleration"],
            evenly_spaced_terms(ACCELERATION_TERMS, u["acceleration"]),
        ),
    ]
    vu = (-VOLTAGE_LIMIT, VOLTAGE_LIMIT)
    output = FuzzyVariable("voltage", vu, evenly_spaced_terms(VOLTAGE_TERMS, vu))
    return MamdaniSystem(
        inputs,
        output,
        RULES_SCORBOT,
        and_op=and_op,
        accumulation=accumulation,
        defuzz=defuzz,
        resolution=resolution,
    )


def scorbot_table4(**options: Any) -> tuple[MamdaniSystem, MamdaniSystem, MamdaniSystem]:
    """The three SCORBOT joint systems (base, shoulder, elbow), Table 4; ``options`` are
    those of :func:`scorbot_fuzzy_system` (resolution, defuzz, and_op, accumulation)."""
    return tuple(scorbot_fuzzy_system(j, **options) for j in range(3))  # type: ignore[return-value]


#: name -> function returning one MamdaniSystem per joint.
PRESETS: dict[str, Callable[..., tuple[MamdaniSystem, ...]]] = {"scorbot-table4": scorbot_table4}


def preset(name: str, field: str = "rule_base") -> tuple[MamdaniSystem, ...]:
    """The systems of preset ``name`` (see ``PRESETS``), ValidationError naming ``field``
    for an unknown name."""
    if name not in PRESETS:
        raise ValidationError(field, f"unknown rule base {name!r}; presets: {', '.join(PRESETS)}")
    return PRESETS[name]()
