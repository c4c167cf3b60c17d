"""armbench: model robot arms, simulate them under closed-loop control, compare controllers."""

__version__ = "0.1.0"

from . import controllers, metrics, robots, trajectory  # noqa: E402
from . import plugins as _plugins  # noqa: E402
from .errors import ArmbenchError, DivergenceError, UnreachableError, ValidationError  # noqa: E402
from .events import Payload, PowerFailure, TorquePulse, TorqueStep  # noqa: E402
from .plant import PlantOptions  # noqa: E402
from .result import Result, load_result  # noqa: E402
from .sensors import Sensors  # noqa: E402
from .simulation import Scenario, simulate  # noqa: E402

# The composition root names the upper layer: the studies register their own reference
# kinds when imported, and a registry imports them the first time it misses a name.
_plugins.add("armbench.studies")

__all__ = [
    "ArmbenchError",
    "DivergenceError",
    "Payload",
    "PlantOptions",
    "PowerFailure",
    "Result",
    "Scenario",
    "Sensors",
    "TorquePulse",
    "TorqueStep",
    "UnreachableError",
    "ValidationError",
    "controllers",
    "load_result",
    "metrics",
    "robots",
    "simulate",
    "trajectory",
]
