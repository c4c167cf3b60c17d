"""Fuzzy control: a Mamdani inference engine (:mod:`.engine`), its tabulated control
surface (:mod:`.surface`) and published rule bases as presets (:mod:`.presets`, the
SCORBOT-ER V plus Table 4 controllers). See docs/fuzzy-scorbot.md."""

from armbench.control.fuzzy.engine import (
    FuzzyVariable,
    Gaussian,
    MamdaniSystem,
    MembershipFunction,
    Rule,
    Trapezoidal,
    Triangular,
    defuzz_bisector,
    defuzz_centroid,
    defuzz_mom,
    evenly_spaced_terms,
)
from armbench.control.fuzzy.presets import (
    ACCELERATION_TERMS,
    ERROR_TERMS,
    PRESETS,
    RULES_SCORBOT,
    SCORBOT_RULE_TABLES,
    SCORBOT_UNIVERSES,
    SPEED_TERMS,
    VOLTAGE_LIMIT,
    VOLTAGE_TERMS,
    preset,
    rule_table,
    scorbot_fuzzy_system,
    scorbot_table4,
)
from armbench.control.fuzzy.surface import ControlSurface, cached_surface

__all__ = [
    "ACCELERATION_TERMS",
    "ControlSurface",
    "ERROR_TERMS",
    "FuzzyVariable",
    "Gaussian",
    "MamdaniSystem",
    "MembershipFunction",
    "PRESETS",
    "RULES_SCORBOT",
    "Rule",
    "SCORBOT_RULE_TABLES",
    "SCORBOT_UNIVERSES",
    "SPEED_TERMS",
    "Trapezoidal",
    "Triangular",
    "VOLTAGE_LIMIT",
    "VOLTAGE_TERMS",
    "cached_surface",
    "defuzz_bisector",
    "defuzz_centroid",
    "defuzz_mom",
    "evenly_spaced_terms",
    "preset",
    "rule_table",
    "scorbot_fuzzy_system",
    "scorbot_table4",
]
