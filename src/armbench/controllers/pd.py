"""Joint-space PD control (Craig Eq. 8.46; textbook partitioned servo), optionally with a
constant feed-forward of the reference acceleration. The minimal controller the
simulation loop is tested with; the rest of the PID family lives in ``pid.py``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from .base import Controller, Measurement, Reference, check_period, gain_vector


@dataclass(frozen=True)
class PD(Controller):
    """u = Kp (q_ref - q) + Kv (qd_ref - qd), per joint; torque [N m] or voltage [V]
    depending on ``output``."""

    Kp: Any
    Kv: Any
    Ts: float = 1e-3
    output_kind: str = "torque"

    name: ClassVar[str] = "pd"

    def __post_init__(self) -> None:
        object.__setattr__(self, "Ts", check_period(self.Ts))
        object.__setattr__(self, "Kp", gain_vector(self.Kp, None, "Kp"))
        object.__setattr__(self, "Kv", gain_vector(self.Kv, None, "Kv", allow_zero=True))
        if self.output_kind not in ("torque", "voltage"):
            from ..errors import ValidationError

            raise ValidationError(
                "output_kind", f"must be 'torque' or 'voltage', got {self.output_kind!r}"
            )

    @property
    def output(self) -> str:  # type: ignore[override]
        return self.output_kind

    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        return self.Kp * (r.q - y.q) + self.Kv * (r.qd - y.qd)
