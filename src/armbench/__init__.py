"""armbench: model robot arms, simulate them under closed-loop control, compare controllers.

The public names below are imported on first use (PEP 562), so ``import armbench`` and
the command line's ``--help`` start in a fraction of a second; ``armbench.Scenario`` or
``from armbench import simulate`` import what they need then.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

from . import plugins as _plugins

__version__ = "0.2.0"

# The composition root names the upper layer: the studies register their own reference
# kinds when imported, and a registry imports them the first time it misses a name.
_plugins.add("armbench.studies")

# public name -> module that defines it (a module's own name for the subpackages)
_LAZY = {
    "ArmbenchError": ".errors",
    "DivergenceError": ".errors",
    "UnreachableError": ".errors",
    "ValidationError": ".errors",
    "EncoderFault": ".events",
    "EnvironmentChange": ".events",
    "Environment": ".environment",
    "ForceSensor": ".force_sensor",
    "Payload": ".events",
    "PowerFailure": ".events",
    "TorquePulse": ".events",
    "TorqueStep": ".events",
    "PlantOptions": ".plant",
    "Result": ".result",
    "load_result": ".result",
    "Sensors": ".sensors",
    "Scenario": ".simulation",
    "simulate": ".simulation",
    "simulate_branches": ".simulation",
    "RunSummary": ".result",
    "batch": ".batch",
    "controllers": ".controllers",
    "metrics": ".metrics",
    "robots": ".robots",
    "trajectory": ".trajectory",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        # any other submodule (armbench.io, armbench.loop...) also resolves on first use
        if name.startswith("_") or importlib.util.find_spec(f"{__name__}.{name}") is None:
            raise AttributeError(f"module 'armbench' has no attribute {name!r}")
        mod = f".{name}"
    m = importlib.import_module(mod, __name__)
    value = m if mod == f".{name}" else getattr(m, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
