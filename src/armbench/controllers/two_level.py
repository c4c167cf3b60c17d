"""Two-level (supervisor + joint servo) control, as on the PUMA 560 (lecture notes, "Control
System Architecture of PUMA-Robot"): a supervisor (the DEC LSI-11) sends joint set-points
at 35.7 Hz (28 ms); the distance from the current set-point to the new goal is
interpolated in 8, 16, 32 (usual) or 64 increments for a joint servo running at 1143 Hz
(0.875 ms = 28 ms / 32).

``TwoLevel(servo, increments)`` runs ``servo`` (any controller) every sample at its own
period and feeds it, instead of the reference, the supervisor's interpolated set-point: at
every ``increments``-th sample the supervisor reads the reference one supervisor period
ahead (the goal) and the set-point then moves linearly from the previous goal to it over
``increments`` samples (velocity = the segment's slope, acceleration 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..errors import ValidationError
from .base import Controller, Measurement, Reference, SimContext


@dataclass(frozen=True)
class TwoLevel(Controller):
    """servo: the joint controller; increments: servo samples per supervisor sample."""

    servo: Controller
    increments: int = 32
    name: ClassVar[str] = "two-level"

    def __post_init__(self) -> None:
        if not isinstance(self.servo, Controller):
            raise ValidationError("servo", "must be an armbench controller")
        if not (isinstance(self.increments, int) and self.increments >= 1):
            raise ValidationError(
                "increments",
                f"must be a whole number >= 1 (PUMA: 8, 16, 32, 64), got {self.increments!r}",
            )

    @property
    def Ts(self) -> float:  # type: ignore[override]
        return self.servo.Ts

    @property
    def output(self) -> str:  # type: ignore[override]
        return self.servo.output

    @property
    def supervisor_period(self) -> float:
        return self.increments * self.servo.Ts

    @classmethod
    def puma560(cls, servo: Controller) -> TwoLevel:
        """The PUMA 560's 1143 Hz servo under a 35.7 Hz supervisor, 32 increments."""
        if abs(servo.Ts - 0.028 / 32) > 1e-12:
            raise ValidationError(
                "servo.Ts", f"must be 0.875 ms for the PUMA preset, got {servo.Ts:g} s"
            )
        return cls(servo=servo, increments=32)

    def init_state(self, ctx: SimContext) -> dict[str, Any]:
        return {
            "servo": self.servo.init_state(ctx),
            "ref": ctx.ref_q,
            "start": np.array(ctx.ref_q[0], dtype=float),
            "goal": np.array(ctx.ref_q[0], dtype=float),
            "setpoints": [],
        }

    def step(self, state: dict[str, Any], t: float, y: Measurement, r: Reference) -> np.ndarray:
        k, inc = r.k, self.increments
        i = k % inc
        if i == 0:  # a supervisor sample: the next goal, one supervisor period ahead
            ref = state["ref"]
            state["start"] = state["goal"]
            state["goal"] = np.array(ref[min(k + inc, ref.shape[0] - 1)], dtype=float)
        start, goal = state["start"], state["goal"]
        slope = (goal - start) / self.supervisor_period
        sp = Reference(
            q=start + (goal - start) * (i / inc), qd=slope, qdd=np.zeros_like(slope), k=k
        )
        state["setpoints"].append(sp.q)
        return self.servo.step(state["servo"], t, y, sp)

    def copy_state(self, state: dict[str, Any]) -> dict[str, Any]:
        new = dict(state)
        new["servo"] = self.servo.copy_state(state["servo"])
        new["setpoints"] = list(state["setpoints"])
        return new

    def stats(self, state: dict[str, Any]) -> dict[str, Any]:
        return {
            "servo": self.servo.stats(state["servo"]),
            "supervisor_period": self.supervisor_period,
        }
