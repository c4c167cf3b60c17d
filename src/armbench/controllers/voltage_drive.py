"""Voltage drive: run a torque-commanding controller through the inverse actuator model.

The SCORBOT's amplifiers drive the Pittman motors with a voltage (paper, Fig. 3: the
computed-torque law "includes the dynamic model of the robot actuators together with the
movement transmission ratio (belt)"). This wrapper turns the inner controller's joint
torque tau into the motor voltage that produces it, with the exact quasi-static inverse of
the actuator model (:meth:`armbench.actuators.Actuator.voltage_for_torque`)::

    V = (tau + N^2 Bm qd) R / (N Kt) + Ke N qd

clipped at +-V_max (the simulator saturates and counts it too). The rotor inertia N^2 Jm
is not in this inverse: an inner controller that wants it cancelled includes it in its
own model (computed torque's ``include_rotor``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..errors import ValidationError
from ..jit import njit as _njit
from .base import Controller, Measurement, Reference, SimContext


@_njit
def _volts(tau, qd, c1, c2, c3, vmax):  # pragma: no cover - numba
    out = np.empty(tau.shape[0])
    for j in range(tau.shape[0]):
        v = (tau[j] + c2[j] * qd[j]) * c1[j] + c3[j] * qd[j]
        out[j] = min(max(v, -vmax[j]), vmax[j])
    return out


@dataclass(frozen=True)
class VoltageDrive(Controller):
    """``VoltageDrive(inner, model)``: inner's torque -> motor voltage via model's actuators."""

    inner: Controller
    model: Any  # a Robot whose actuators describe the drives
    name: ClassVar[str] = "voltage-drive"
    output: ClassVar[str] = "voltage"

    def __post_init__(self) -> None:
        if self.inner.output != "torque":
            raise ValidationError("inner", "must be a torque-commanding controller")
        if not self.model.has_motors:
            raise ValidationError("model", f"{self.model.name} has no motors to drive")
        acts = self.model.actuators
        object.__setattr__(self, "_N", np.array([a.ratio for a in acts]))
        object.__setattr__(
            self, "_c1", np.array([a.motor.R / (a.ratio * a.motor.Kt) for a in acts])
        )
        object.__setattr__(self, "_c2", np.array([a.ratio**2 * a.motor.Bm for a in acts]))
        object.__setattr__(self, "_c3", np.array([a.motor.Ke * a.ratio for a in acts]))
        object.__setattr__(self, "_vmax", np.array([a.motor.V_max for a in acts]))

    @property
    def Ts(self) -> float:  # type: ignore[override]
        return self.inner.Ts

    def init_state(self, ctx: SimContext) -> Any:
        return self.inner.init_state(ctx)

    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        tau = np.asarray(self.inner.step(state, t, y, r), dtype=float)
        return _volts(tau, y.qd, self._c1, self._c2, self._c3, self._vmax)

    def stats(self, state: Any) -> dict[str, Any]:
        return self.inner.stats(state)
