"""The controllers of the thesis on model reference adaptive control of the Stanford
manipulator with a rule-based supervisor, with the settings it states: the three
decentralized MRACs (section 4.1), the rule-based supervisor (chapter 5) and the computed
torque it compares them with (section 4, Eq. 3.1).

A thesis' settings belong to the study that reproduces it, not to the controller classes.
"""

from __future__ import annotations

from typing import Any

from armbench.control.computed_torque import ComputedTorque
from armbench.control.mrac import MRAC
from armbench.control.supervisor import RuleBasedSupervisor

__all__ = ["computed_torque", "mrac", "supervisor"]


def mrac(subsystem: int, model: Any = None, **kw: Any) -> MRAC:
    """Control 1, 2 or 3 with the thesis' settings (section 4.1): Ts = 2.5 ms, c = 0.5 (in
    0.3..0.6), lam = 0.98, F(0) = 10000 I, voltage output."""
    opts: dict[str, Any] = dict(c=0.5, lam=0.98, F0=1e4, Ts=2.5e-3, model=model)
    opts.update(kw)
    return MRAC(subsystem=subsystem, **opts)


def supervisor(model: Any = None, **kw: Any) -> RuleBasedSupervisor:
    """The thesis' supervisor (chapter 5): control 1 (11-parameter MRAC) as robust,
    control 2 (3-parameter MRAC) as default, the printed constants."""
    return RuleBasedSupervisor(robust=mrac(1, model=model), default=mrac(2, model=model), **kw)


def computed_torque(model: Any = None, *, inertia_error: float = 1.1, **kw: Any) -> ComputedTorque:
    """The thesis' computed torque (section 4, Eq. 3.1): Kp = 100, Kd = 20 (critically
    damped), with the controller's inertia model off by 10 % (``inertia_error``);
    ``model`` defaults to the built-in Stanford arm."""
    if model is None:
        from armbench.model.robots import load

        model = load("stanford")
    if inertia_error != 1.0:
        model = model.perturbed(inertia=inertia_error, name=f"{model.name} (model)")
    return ComputedTorque(model=model, Kp=100.0, Kd=20.0, **kw)
