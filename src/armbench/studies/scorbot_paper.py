"""The controllers of the paper "Trajectory Tracking and Disturbance Rejection Performance
Analysis of Classical and Advanced Controllers for a SCORBOT Robot" with the settings it
prints: computed torque (Table 2), predictive control with gravity compensation (Table 3),
the Mamdani fuzzy controllers (Table 4) and the anti-windup PID (Eq. 11, Table 5).

A paper's settings belong to the study that reproduces it, not to the controller classes:
the classes are the laws, these functions the paper's instances of them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from armbench.control.computed_torque import ComputedTorque
from armbench.control.fuzzy.controller import FuzzyController
from armbench.control.mpc import MPCGravity
from armbench.control.pid import PID

__all__ = ["computed_torque_table2", "fuzzy_table4", "mpc_table3", "pid_table5"]


def _arm(model: Any) -> Any:
    if model is not None:
        return model
    from armbench.model.robots import load

    return load("scorbot-er-v-plus")


def pid_table5(model: Any = None, Ts: float = 1e-3, *, scale: float = 1.0, **kw: Any) -> PID:
    """The anti-windup PID, Eq. (11) with the gains of Table 5 (base/shoulder/elbow: Kp
    140/110/80, Ti 0.17/0.2/0.2 s, Td 0.22/0.182/0.2 s, KT 2.018/1.401/2.062 1/s), voltage
    output limited to the motors' supply (``V_max`` of the arm's motors; 19.1 V, the
    paper's output universe of Table 4). ``scale`` multiplies Kp (Ti, Td, KT kept); other
    keywords override the PID's fields (e.g. ``derivative_source="measured"``)."""
    vmax = np.array([a.motor.V_max for a in _arm(model).actuators])
    opts: dict[str, Any] = dict(
        KT=[2.018, 1.401, 2.062],
        form="velocity",
        output_kind="voltage",
        u_min=-vmax,
        u_max=vmax,
        Ts=Ts,
        model=model,
    )
    opts.update(kw)
    return PID.from_time_constants(
        Kp=np.array([140.0, 110.0, 80.0]) * scale,
        Ti=[0.17, 0.2, 0.2],
        Td=[0.22, 0.182, 0.2],
        **opts,
    )


def computed_torque_table2(model: Any = None, **kw: Any) -> ComputedTorque:
    """Computed torque, Eq. (6), with Table 2's gains (Kp 4000/12000/16000, Kv 0.8/0.2/0.2,
    our Kd); ``model`` defaults to the built-in SCORBOT-ER V plus (an exact model)."""
    return ComputedTorque(model=_arm(model), Kp=[4000.0, 12000.0, 16000.0], Kd=[0.8, 0.2, 0.2],
                          **kw)  # fmt: skip


def mpc_table3(model: Any, **overrides: Any) -> MPCGravity:
    """Predictive control with gravity compensation, Eqs. (9)-(10), Table 3: Ts = 1 ms,
    prediction horizons N2 = 38/14/16, control horizons Nu = 8/3/4."""
    kw: dict[str, Any] = dict(Ts=1e-3, N2=(38, 14, 16), Nu=(8, 3, 4))
    kw.update(overrides)
    return MPCGravity(model=model, **kw)


def fuzzy_table4(**options: Any) -> FuzzyController:
    """The Mamdani controllers of Table 4 (universes and terms as printed; the rule base,
    which the paper does not print, as rebuilt in the preset ``"scorbot-table4"``)."""
    return FuzzyController(rule_base="scorbot-table4", **options)
