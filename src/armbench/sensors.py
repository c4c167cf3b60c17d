"""Sensor options: what the controller sees instead of the true state.

* Encoders: positions quantized to one count, counts per *motor* revolution through the
  gears (``Actuator.encoder_counts * ratio / 2 pi`` counts per joint radian); joints
  without an encoder are read exactly.
* Velocity: ``"true"`` (an ideal tachometer), ``"difference"`` (backward difference of the
  measured position, as on the PUMA 560, which has no tachometer: lecture notes) or
  ``"filter"`` (that difference through a first-order low-pass with time constant
  ``velocity_tau``). Acceleration is always the backward difference of the velocity.
* Optional white noise on position and velocity from a generator seeded by the
  scenario's seed, and a measurement delay of whole samples.

``Sensors.ideal()`` is perfect sensing: a setting, not a separate code path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from .errors import ValidationError


@dataclass(frozen=True)
class Sensors:
    quantize: bool = True
    velocity: Literal["true", "difference", "filter"] = "true"
    velocity_tau: float = 0.005
    noise_q: float = 0.0
    noise_qd: float = 0.0
    delay: int = 0

    def __post_init__(self) -> None:
        if self.velocity not in ("true", "difference", "filter"):
            raise ValidationError(
                "sensors.velocity",
                f"must be 'true', 'difference' or 'filter', got {self.velocity!r}",
            )
        if not (math.isfinite(self.velocity_tau) and self.velocity_tau > 0):
            raise ValidationError(
                "sensors.velocity_tau", f"must be positive, got {self.velocity_tau!r}"
            )
        for f in ("noise_q", "noise_qd"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v >= 0):
                raise ValidationError(f"sensors.{f}", f"must be >= 0, got {v!r}")
        if not (isinstance(self.delay, int) and self.delay >= 0):
            raise ValidationError(
                "sensors.delay", f"must be a whole number of samples >= 0, got {self.delay!r}"
            )

    @classmethod
    def ideal(cls) -> Sensors:
        return cls(quantize=False, velocity="true")
