"""Events at given times: torque disturbances, payload grasp/release, power failures,
parameter changes. Events are immutable descriptions; the simulator applies them.

All times are in seconds from the start of the run; joints are 0-based indices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .errors import ValidationError

if TYPE_CHECKING:
    from .robot import Robot


def _time(t: float, field_: str) -> float:
    t = float(t)
    if not math.isfinite(t) or t < 0:
        raise ValidationError(field_, f"must be a time >= 0 s, got {t!r}")
    return t


@dataclass(frozen=True)
class Event:
    t: float

    kind = "event"

    def check(self, n: int, duration: float, where: str) -> None:
        _time(self.t, f"{where}.t")
        if self.t > duration:
            raise ValidationError(
                f"{where}.t",
                f"event at t = {self.t:g} s is after the end of the run ({duration:g} s)",
            )


@dataclass(frozen=True)
class _JointEvent(Event):
    joint: int = 0

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)
        if not (isinstance(self.joint, int | np.integer) and 0 <= self.joint < n):
            raise ValidationError(
                f"{where}.joint",
                f"unknown joint index {self.joint!r}; allowed 0..{n - 1} (0-based)",
            )


@dataclass(frozen=True)
class TorqueStep(_JointEvent):
    """An external torque [N m] (force [N] on a prismatic joint) on ``joint`` from ``t``
    on, added to the joint's applied torque (the SCORBOT test: 2 N m on the elbow at 13 s)."""

    torque: float = 0.0
    kind = "torque_step"

    def profile(self, t: np.ndarray) -> np.ndarray:
        return np.where(t >= self.t - 1e-12, self.torque, 0.0)


@dataclass(frozen=True)
class TorquePulse(_JointEvent):
    """An external torque on ``joint`` during [t, t + width)."""

    torque: float = 0.0
    width: float = 0.1
    kind = "torque_pulse"

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)
        if not self.width > 0:
            raise ValidationError(f"{where}.width", f"must be positive, got {self.width!r}")

    def profile(self, t: np.ndarray) -> np.ndarray:
        on = (t >= self.t - 1e-12) & (t < self.t + self.width - 1e-12)
        return np.where(on, self.torque, 0.0)


@dataclass(frozen=True)
class Payload(Event):
    """Grasp (mass > 0) or release (mass = 0) a rigid payload at the tool: com in the tool
    frame [m], inertia about the com [kg m^2] (the Stanford test: a 5.4 kg cube at 0.6 s)."""

    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[tuple[float, ...], ...] | None = None
    kind = "payload"

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)
        if not (math.isfinite(self.mass) and self.mass >= 0):
            raise ValidationError(
                f"{where}.mass", f"must be >= 0 kg (0 releases), got {self.mass!r}"
            )

    def apply(self, robot: Robot) -> Robot:
        inertia = None if self.inertia is None else np.asarray(self.inertia, float)
        return robot.with_payload(self.mass, self.com, inertia)


@dataclass(frozen=True)
class PowerFailure(Event):
    """The commands are forced to zero for ``samples`` controller samples from ``t`` (zero
    volts: the amplifier shorts the armature, so back-EMF brakes; zero torque for
    torque-commanding controllers). The controller keeps running on its measurements."""

    samples: int = 1
    kind = "power_failure"

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)
        if not (isinstance(self.samples, int | np.integer) and self.samples >= 1):
            raise ValidationError(
                f"{where}.samples", f"must be an integer >= 1, got {self.samples!r}"
            )


@dataclass(frozen=True)
class ParameterChange(Event):
    """From ``t`` on the plant is ``robot`` (same joints), e.g. a changed friction or link."""

    robot: Robot | None = field(default=None, compare=False)
    kind = "parameter_change"

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)
        if self.robot is None or self.robot.n != n:
            raise ValidationError(f"{where}.robot", f"must be a Robot with {n} joints")
