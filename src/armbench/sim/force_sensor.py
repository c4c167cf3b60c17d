"""The wrist force sensor: what the controller sees of the contact force.

A wrist force/torque sensor at the tool reports the force the environment applies on the
tool, in the base frame (the contact acts at the tool point, so its moment about the tool
point, the sensor's torque, is zero and not reported). Per axis, at every controller
sample k (period dt)::

    raw      F_k + w_k                 w_k white noise, std ``noise`` [N] (seeded)
    filter   s_k = s_{k-1} + alpha (raw - s_{k-1}),  alpha = dt / (dt + tau)
             (first-order low-pass, backward Euler; tau = 0: no filter)
    reading  y_k = resolution * round(s_k / resolution)   (the ADC; 0: not quantized)

The order follows the hardware: strain-gauge noise enters before the sensor's analog
filter, the converter quantizes what comes out. The reading is what
:class:`armbench.control.base.Measurement` carries as ``F``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from armbench.util.errors import ValidationError
from armbench.util.jit import njit

__all__ = ["CONTACT_LOG", "FORCE_SENSOR", "ForceSensor", "sense_force"]

f8 = np.float64
# the sensor's settings, merged into the loop's spec record
FORCE_SENSOR = np.dtype([("fs_alpha", f8), ("fs_resolution", f8)])
# per sample: the true contact force on the tool, the tool point, the penetration, the
# sensor's noise, its filter state and its reading (held between controller samples)
CONTACT_LOG = np.dtype(
    [
        ("F", f8, 3),
        ("x", f8, 3),
        ("depth", f8),
        ("noise", f8, 3),
        ("filt", f8, 3),
        ("F_meas", f8, 3),
    ]
)


@dataclass(frozen=True)
class ForceSensor:
    """noise: white noise std per axis [N]; tau: low-pass time constant [s] (0: none);
    resolution: one count of the converter [N] (0: exact). ``ForceSensor.ideal()`` (the
    default) reads the contact force exactly."""

    noise: float = 0.0
    tau: float = 0.0
    resolution: float = 0.0

    def __post_init__(self) -> None:
        for f in ("noise", "tau", "resolution"):
            v = getattr(self, f)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ValidationError(f"force_sensor.{f}", f"must be a number >= 0, got {v!r}")

    @classmethod
    def ideal(cls) -> ForceSensor:
        return cls()

    def spec(self, dt: float) -> np.ndarray:
        """The FORCE_SENSOR record for a controller period dt."""
        s = np.zeros(1, FORCE_SENSOR)
        s["fs_alpha"] = dt / (dt + self.tau)
        s["fs_resolution"] = self.resolution
        return s

    def noise_table(self, K: int, seed: int) -> np.ndarray:
        """(K+1, 3) noise samples, from their own stream of ``seed`` (the joint sensors'
        noise is unchanged by adding a force sensor)."""
        if self.noise <= 0:
            return np.zeros((K + 1, 3))
        return np.random.default_rng([seed, 13]).normal(0.0, self.noise, (K + 1, 3))


@njit
def sense_force(alpha, resolution, row, prev, started, yF):  # pragma: no cover - numba
    """The sensor at one controller sample (module doc): ``row`` the CONTACT_LOG record of
    this sample (its true F and noise in, its filter state and reading out), ``prev`` the
    record of the previous controller sample (its filter state), ``started`` False at the
    first reading (the filter starts at the raw value); the reading also goes to ``yF``."""
    for a in range(3):
        raw = row.F[a] + row.noise[a]
        s = prev.filt[a] + alpha * (raw - prev.filt[a]) if started else raw
        row.filt[a] = s
        if resolution > 0.0:
            s = math.floor(s / resolution + 0.5) * resolution
        row.F_meas[a] = s
        yF[a] = s
