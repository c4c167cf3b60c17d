"""armbench: model robot arms, simulate them under closed-loop control, compare controllers.

The public names below are imported on first use (PEP 562), so ``import armbench`` and
the command line's ``--help`` start in a fraction of a second; ``armbench.Scenario`` or
``from armbench import simulate`` import what they need then.

The package is built in layers, each folder importing only from the folders below it:
``util`` < ``model`` < ``motion``, ``analysis`` < ``control`` < ``sim`` < ``io`` < ``batch``
< ``studies`` < ``report`` < ``cli``. This module is the composition root above them all.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from typing import Any

from armbench.util import plugins as _plugins
from armbench.util.version import __version__ as __version__

# The composition root names the upper layer: the studies register their own reference
# kinds when imported, and a registry imports them the first time it misses a name.
_plugins.add("armbench.studies")

_CONTROLLERS = {
    "AdaptiveComputedTorque": "adaptive",
    "AdaptiveImpedance": "force",
    "BangBang": "bangbang",
    "CartesianPD": "cartesian",
    "ComputedTorque": "computed_torque",
    "ForceControl": "force",
    "FuzzyController": "fuzzy.controller",
    "HybridForcePosition": "force",
    "Impedance": "force",
    "IndependentJoint": "independent_joint",
    "MPCGravity": "mpc",
    "MRAC": "mrac",
    "PD": "pd",
    "PID": "pid",
    "PIDGravity": "pid_gravity",
    "PureImpedance": "force",
    "ResolvedRate": "cartesian",
    "RuleBasedSupervisor": "supervisor",
    "SlotineLi": "slotine_li",
    "TwoLevel": "two_level",
    "VoltageDrive": "voltage_drive",
}
_TRAJECTORIES = (
    "LSPB Analytic CartesianCircle CartesianLine CartesianViaPoints Constant Cubic Quintic "
    "Sampled Sinusoid Step Trajectory ViaPoints"
).split()

# public name -> module that defines it (a module's own path for the subpackages)
_LAZY = {
    "ArmbenchError": "armbench.util.errors",
    "DivergenceError": "armbench.util.errors",
    "UnreachableError": "armbench.util.errors",
    "ValidationError": "armbench.util.errors",
    "Robot": "armbench.model.robot",
    "DH": "armbench.model.robot",
    "Link": "armbench.model.robot",
    "Actuator": "armbench.model.actuators",
    "DCMotor": "armbench.model.actuators",
    "EncoderFault": "armbench.sim.events",
    "EnvironmentChange": "armbench.sim.events",
    "Payload": "armbench.sim.events",
    "PowerFailure": "armbench.sim.events",
    "TorquePulse": "armbench.sim.events",
    "TorqueStep": "armbench.sim.events",
    "Environment": "armbench.sim.environment",
    "ForceSensor": "armbench.sim.force_sensor",
    "PlantOptions": "armbench.sim.plant",
    "Result": "armbench.sim.result",
    "load_result": "armbench.sim.result",
    "RunSummary": "armbench.sim.result",
    "Sensors": "armbench.sim.sensors",
    "Scenario": "armbench.sim.simulate",
    "simulate": "armbench.sim.simulate",
    "simulate_branches": "armbench.sim.simulate",
    **{c: f"armbench.control.{m}" for c, m in _CONTROLLERS.items()},
    **{c: "armbench.motion.trajectory" for c in _TRAJECTORIES},
    # modules under their public names
    "batch": "armbench.batch",
    "controllers": "armbench.control",
    "events": "armbench.sim.events",
    "metrics": "armbench.analysis.metrics",
    "robots": "armbench.model.robots",
    "trajectory": "armbench.motion.trajectory",
}

# Module paths users of 0.2 import (``from armbench.controllers.pd import PD``), served by
# the modules that now hold them.
_OLD_PATHS = {
    "armbench.controllers": "armbench.control",
    "armbench.robots": "armbench.model.robots",
    "armbench.trajectory": "armbench.motion.trajectory",
    "armbench.simulation": "armbench.sim.simulate",
    "armbench.controllers.fuzzy": "armbench.control.fuzzy.controller",
}

__all__ = sorted(_LAZY)


def _new_path(fullname: str) -> str | None:
    for old in sorted(_OLD_PATHS, key=len, reverse=True):
        if fullname == old or fullname.startswith(old + "."):
            return _OLD_PATHS[old] + fullname[len(old) :]
    return None


class _Alias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports an old public module path as the module that now holds it (one object
    under both names, so classes and registries stay the same)."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        new = _new_path(fullname)
        if new is None:
            return None
        return importlib.util.spec_from_loader(fullname, self, origin=new)

    _KEEP = ("__spec__", "__loader__", "__package__", "__path__", "__file__", "__cached__")

    def create_module(self, spec: Any) -> Any:
        new = _new_path(spec.name)
        assert new is not None
        module = importlib.import_module(new)
        spec.loader_state = {k: getattr(module, k) for k in self._KEEP if hasattr(module, k)}
        return module

    def exec_module(self, module: Any) -> None:
        # already executed under its own name: undo the import system's relabelling
        for k, v in module.__spec__.loader_state.items():
            setattr(module, k, v)


if not any(isinstance(f, _Alias) for f in sys.meta_path):
    sys.meta_path.insert(0, _Alias())


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        # any other subpackage (armbench.io, armbench.sim...) also resolves on first use
        if name.startswith("_") or importlib.util.find_spec(f"{__name__}.{name}") is None:
            raise AttributeError(f"module 'armbench' has no attribute {name!r}")
        mod = f"{__name__}.{name}"
    m = importlib.import_module(mod)
    value = m if mod == f"{__name__}.{name}" or name in _MODULE_NAMES else getattr(m, name)
    globals()[name] = value
    return value


_MODULE_NAMES = {"batch", "controllers", "events", "metrics", "robots", "trajectory"}


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})
