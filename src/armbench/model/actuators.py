"""Joint actuators: permanent-magnet DC motors driving the joint through a gearhead and a belt.

The model is the textbook's (Craig, *Control of Manipulators*, Eqs. 8.29-8.32)::

    L di/dt + R i = V - Ke * wm          (armature circuit, back-EMF)
    tau_m        = Kt * i                 (motor torque)
    wm           = N * qd,  N = gear_ratio * belt_ratio
    tau_joint    = N * tau_m - N**2 * (Jm * qdd + Bm * qd)   (rotor reflected to the joint)

A :class:`Drivetrain` describes a compliant transmission (belt stiffness, gear backlash)
for the realistic plant's two-inertia joints. Everything here is a validated, immutable
description; the current (when the inductance is
simulated) is plant state owned by the simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from armbench.model import terms
from armbench.util.errors import ValidationError


def _positive(field: str, value: float, allow_zero: bool = False) -> float:
    value = float(value)
    if not math.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        allowed = "must be >= 0" if allow_zero else "must be > 0"
        raise ValidationError(field, f"{allowed}, got {value!r}")
    return value


@dataclass(frozen=True)
class DCMotor:
    """A permanent-magnet DC motor (SI units, motor side).

    Kt: torque constant [N m/A]; Ke: back-EMF constant [V s/rad]; R: armature resistance
    [ohm]; L: armature inductance [H]; Jm: rotor inertia [kg m^2]; Bm: rotor viscous friction
    [N m s/rad]; V_max: supply voltage limit [V]; I_max: current limit [A].
    """

    Kt: float
    Ke: float
    R: float
    L: float
    Jm: float
    Bm: float
    V_max: float
    I_max: float
    name: str = ""

    def __post_init__(self) -> None:
        for f in ("Kt", "Ke", "R", "V_max", "I_max"):
            object.__setattr__(self, f, _positive(f"motor.{f}", getattr(self, f)))
        for f in ("L", "Jm", "Bm"):
            object.__setattr__(self, f, _positive(f"motor.{f}", getattr(self, f), allow_zero=True))

    @property
    def electrical_time_constant(self) -> float:
        """L / R [s]."""
        return self.L / self.R


@dataclass(frozen=True)
class Actuator:
    """A DC motor with its gearhead and belt/pulley stage.

    ``gear_ratio`` and ``belt_ratio`` are motor turns per output turn (> 0); the total
    reduction is their product. ``encoder_counts`` are counts per *motor* revolution (0 for
    no encoder). ``tachometer``: whether the joint has a velocity sensor; an arm whose
    joints have none (the SCORBOT, the PUMA 560) is sensed by default with its encoders
    and velocity from their differences (:meth:`armbench.sim.sensors.Sensors.for_arm`).
    """

    motor: DCMotor
    gear_ratio: float
    belt_ratio: float = 1.0
    encoder_counts: int = 0
    tachometer: bool = True

    def __post_init__(self) -> None:
        _positive("actuator.gear_ratio", self.gear_ratio)
        _positive("actuator.belt_ratio", self.belt_ratio)
        if int(self.encoder_counts) != self.encoder_counts or self.encoder_counts < 0:
            raise ValidationError(
                "actuator.encoder_counts",
                f"must be a non-negative integer, got {self.encoder_counts!r}",
            )
        if not isinstance(self.tachometer, (bool, np.bool_)):
            raise ValidationError(
                "actuator.tachometer", f"must be true or false, got {self.tachometer!r}"
            )

    @property
    def ratio(self) -> float:
        """Total reduction N = gear_ratio * belt_ratio (motor rad per joint rad)."""
        return self.gear_ratio * self.belt_ratio

    @property
    def reflected_inertia(self) -> float:
        """Rotor inertia seen at the joint, N^2 Jm [kg m^2]."""
        return self.ratio**2 * self.motor.Jm

    @property
    def reflected_damping(self) -> float:
        """Rotor viscous friction seen at the joint, N^2 Bm [N m s/rad]
        (:func:`armbench.model.terms.rotor_damping` per unit speed)."""
        return float(terms.rotor_damping(1.0, self.ratio, self.motor.Bm))

    @property
    def emf_damping(self) -> float:
        """Back-EMF damping at the joint in the quasi-static limit, N^2 Kt Ke / R [N m s/rad]."""
        m = self.motor
        return self.ratio**2 * m.Kt * m.Ke / m.R

    @property
    def torque_per_volt(self) -> float:
        """Stall joint torque per volt in the quasi-static limit, N Kt / R [N m/V]."""
        return self.ratio * self.motor.Kt / self.motor.R

    @property
    def tau_max(self) -> float:
        """Joint torque at the current limit, N Kt I_max [N m]."""
        return self.ratio * self.motor.Kt * self.motor.I_max

    @property
    def counts_per_joint_rad(self) -> float:
        """Encoder counts per joint radian (0 without an encoder)."""
        return self.encoder_counts * self.ratio / (2 * math.pi)

    def voltage_for_torque(self, tau: float, qd: float) -> float:
        """Quasi-static inverse actuator model: the voltage that yields the motor torque at
        the joint ``N Kt i = tau`` at joint speed ``qd``, before saturation; the electrical
        inverse only, no rotor terms (the rotor friction ``N^2 Bm qd`` and inertia act on
        ``tau`` in the plant; a law that compensates them adds them to ``tau``).

        N Kt i = N Kt (V - Ke N qd) / R = tau  solved for V
        (:func:`armbench.model.terms.voltage_for_torque`).
        """
        m = self.motor
        return float(terms.voltage_for_torque(tau, qd, self.ratio, m.Kt, m.Ke, m.R))


@dataclass(frozen=True)
class Drivetrain:
    """The transmission of one joint between the motor (and its encoder) and the link:
    gear backlash and belt compliance, all at the joint (link side of the reduction).

    stiffness K [N m/rad] and damping D [N m s/rad] of the transmission in contact;
    backlash: half-width b of the dead zone [rad] (total play 2 b). The motor-side
    inertia is the rotor's N^2 Jm (no longer armature of the link)."""

    stiffness: float
    damping: float = 0.0
    backlash: float = 0.0

    def __post_init__(self) -> None:
        for f in ("stiffness", "damping", "backlash"):
            v = getattr(self, f)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValidationError(f"plant.drivetrain.{f}", f"must be a number >= 0, got {v!r}")
        if not self.stiffness > 0:
            raise ValidationError("plant.drivetrain.stiffness", "must be positive")
