"""A sinusoidal torque disturbance on one joint: ``amplitude sin(2 pi frequency (t' - t))``
[N m] for every t' >= t, added to the joint's applied torque."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from armbench.sim.events import Event, Schedule
from armbench.util.errors import ValidationError


@dataclass(frozen=True)
class TorqueSine(Event):
    """A sinusoidal external torque [N m] on ``joint`` from ``t`` on: ``amplitude`` [N m],
    ``frequency`` [Hz]."""

    joint: int = 0
    amplitude: float = 0.0
    frequency: float = 1.0
    kind: ClassVar[str] = "torque_sine"

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)  # t: a time within the run
        if not (isinstance(self.joint, int) and 0 <= self.joint < n):
            raise ValidationError(f"{where}.joint", f"must be a joint index 0..{n - 1}")
        if not (math.isfinite(self.frequency) and self.frequency > 0):
            raise ValidationError(f"{where}.frequency", "must be a positive frequency [Hz]")

    def schedule(self, s: Schedule) -> None:
        on = s.t >= self.t - 1e-12  # the loop's sample times, (K+1,)
        wave = self.amplitude * np.sin(2 * np.pi * self.frequency * (s.t - self.t))
        s.tau_ext[:, self.joint] += np.where(on, wave, 0.0)
