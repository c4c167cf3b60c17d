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

from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from armbench.control.base import Controller, Measurement, Reference, SimContext
from armbench.util.errors import ValidationError

__all__ = ["TwoLevel", "TwoLevelState"]


@dataclass
class TwoLevelState:
    """Run state of :class:`TwoLevel`: the servo's state, the run's reference (read one
    supervisor period ahead), the segment being interpolated and the set-points sent."""

    servo: Any
    ref: np.ndarray
    start: np.ndarray
    goal: np.ndarray
    setpoints: list[np.ndarray] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class TwoLevel(Controller):
    """servo: the joint controller; increments: servo samples per supervisor sample.
    ``Ts`` and ``output_kind`` are the servo's (not parameters). Python path only (the
    set-point needs the sample index, which a compiled step is not given)."""

    servo: Controller
    increments: int = 32
    Ts: float = field(default=0.0, init=False)
    output_kind: str | None = field(default=None, init=False)

    name: ClassVar[str] = "two-level"
    outputs: ClassVar[tuple[str, ...]] = ("torque", "voltage")

    def __post_init__(self) -> None:
        if not isinstance(self.servo, Controller):
            raise ValidationError("servo", "must be an armbench controller")
        if not (isinstance(self.increments, int) and self.increments >= 1):
            raise ValidationError(
                "increments",
                f"must be a whole number >= 1 (PUMA: 8, 16, 32, 64), got {self.increments!r}",
            )
        object.__setattr__(self, "Ts", self.servo.Ts)
        object.__setattr__(self, "output_kind", self.servo.output)
        super().__post_init__()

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

    def init_state(self, ctx: SimContext) -> TwoLevelState:
        return TwoLevelState(
            servo=self.servo.init_state(ctx),
            ref=ctx.ref_q,
            start=np.array(ctx.ref_q[0], dtype=float),
            goal=np.array(ctx.ref_q[0], dtype=float),
        )

    def step(self, state: TwoLevelState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        k, inc = r.k, self.increments
        i = k % inc
        if i == 0:  # a supervisor sample: the next goal, one supervisor period ahead
            ref = state.ref
            state.start = state.goal
            state.goal = np.array(ref[min(k + inc, ref.shape[0] - 1)], dtype=float)
        start, goal = state.start, state.goal
        slope = (goal - start) / self.supervisor_period
        sp = Reference(
            q=start + (goal - start) * (i / inc), qd=slope, qdd=np.zeros_like(slope), k=k
        )
        state.setpoints.append(sp.q)
        return self.servo.step(state.servo, t, y, sp)

    def copy_state(self, state: TwoLevelState) -> TwoLevelState:
        return TwoLevelState(
            servo=self.servo.copy_state(state.servo),
            ref=state.ref,
            start=state.start.copy(),
            goal=state.goal.copy(),
            setpoints=list(state.setpoints),
        )

    def stats(self, state: TwoLevelState) -> dict[str, Any]:
        return {
            "servo": self.servo.stats(state.servo),
            "supervisor_period": self.supervisor_period,
        }
