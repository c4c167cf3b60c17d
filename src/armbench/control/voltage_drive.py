"""Voltage drive: run a torque-commanding controller through the inverse actuator model.

The SCORBOT's amplifiers drive the Pittman motors with a voltage (paper, Fig. 3: the
computed-torque law "includes the dynamic model of the robot actuators together with the
movement transmission ratio (belt)"). This wrapper turns the inner controller's torque tau
into the motor voltage that produces it, with the exact quasi-static inverse of the
armature circuit (:func:`armbench.model.terms.voltage_for_torque`)::

    V = tau R / (N Kt) + Ke N qd        (so that N Kt i = tau at the measured speed qd)

clipped at +-V_max (the simulator saturates and counts it too). A torque command means
the same here as through the current loop: the motor's torque at the joint, ``N Kt i``,
on which the plant's rotor inertia ``N^2 Jm`` and rotor friction ``N^2 Bm qd`` act. This
drive compensates neither; an inner controller that wants them cancelled includes them in
its own model (computed torque's ``include_rotor``, which adds ``N^2 Jm v + N^2 Bm qd``),
so the rotor friction is counted once, by the law. (Armbench 0.2's inverse added
``N^2 Bm qd`` as well, and computed torque with ``include_rotor`` compensated it twice.)
What remains between this drive and a current loop is the back-EMF's change within a held
sample: the voltage inverts it at the sample's speed. The wrapper runs on the inner
controller's period and state; it has no compiled step (the inner one's would need the
inverse fused into it), so it takes the per-sample Python path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from armbench.control.base import Controller, Measurement, Reference, SimContext, joint_terms
from armbench.model import terms
from armbench.util.errors import ValidationError

__all__ = ["VoltageDrive"]


@dataclass(frozen=True, eq=False)
class VoltageDrive(Controller):
    """``VoltageDrive(inner, model)``: inner's torque (the motor torque at the joint,
    ``N Kt i``) -> motor voltage via model's actuators, no rotor terms added (module doc).
    ``Ts`` is the inner controller's (not a parameter)."""

    inner: Controller
    model: Any  # a Robot whose actuators describe the drives
    Ts: float = field(default=0.0, init=False)

    name: ClassVar[str] = "voltage-drive"
    outputs: ClassVar[tuple[str, ...]] = ("voltage",)

    def __post_init__(self) -> None:
        if not isinstance(self.inner, Controller):
            raise ValidationError("inner", "must be an armbench controller")
        if self.inner.output != "torque":
            raise ValidationError("inner", "must be a torque-commanding controller")
        if not self.model.has_motors:
            raise ValidationError("model", f"{self.model.name} has no motors to drive")
        object.__setattr__(self, "Ts", self.inner.Ts)
        super().__post_init__()
        jt = joint_terms(self.model)
        object.__setattr__(self, "_joints", jt)
        object.__setattr__(self, "_vmax", np.array([a.motor.V_max for a in self.model.actuators]))

    def init_state(self, ctx: SimContext) -> Any:
        return self.inner.init_state(ctx)

    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        tau = np.asarray(self.inner.step(state, t, y, r), dtype=float)
        k = self._joints
        V = terms.voltage_for_torque(tau, y.qd, k.N, k.Kt, k.Ke, k.R)
        return terms.clip(V, -self._vmax, self._vmax)

    def copy_state(self, state: Any) -> Any:
        return self.inner.copy_state(state)

    def stats(self, state: Any) -> dict[str, Any]:
        return self.inner.stats(state)
