"""Sensor options: what the controller sees instead of the true state.

The position sensors of the lecture (the lecture "Introduction to Robotics, Lecture 10 (Technical
Aspects of Multimodal Systems)",
"Internal sensors"), ``position``:

* ``"incremental"`` (default): an optical incremental encoder on the motor shaft, positions
  quantized to one count, counts per *motor* revolution through the gears
  (``Actuator.encoder_counts * ratio / 2 pi`` counts per joint radian; the PUMA 560's
  0.0001 rad/bit); joints without an encoder are read exactly.
* ``"absolute"``: an absolute encoder on the joint, ``bits`` per joint turn (the lecture's
  5-bit example: 32 positions, 11.25 deg).
* ``"resolver"``: a resolver on the motor shaft: a continuous angle read through a
  resolver-to-digital converter of ``bits`` per motor revolution, plus the white noise
  ``noise_q`` (the analog signal's).
* ``quantize=False``: the exact angle.

Velocity: ``"true"`` (an ideal tachometer), ``"tachometer"`` (a DC tachometer on the motor:
the true speed times ``1 + tach_ripple sin(tach_ripple_cycles theta_motor)``, the
commutator ripple, plus the noise ``noise_qd``), ``"difference"`` (backward difference of
the measured position, as on the PUMA 560, which has no tachometer: lecture notes) or
``"filter"`` (that difference through a first-order low-pass with time constant
``velocity_tau``). Acceleration is always the backward difference of the velocity.

An arm's own sensing is :meth:`Sensors.for_arm` (the SCORBOT and the PUMA 560: motor
encoders only, velocity by differences); ideal sensing is :meth:`Sensors.ideal`.
* Optional white noise on position and velocity from a generator seeded by the
  scenario's seed, and a measurement delay of whole samples.

* Encoder faults (:class:`armbench.sim.events.EncoderFault`) act here: during a fault window a
  joint's reading is stuck at its last value; a "stuck" reading is right again after the
  window, "dropped" counts are lost for good (the reading then carries the offset).

``Sensors.ideal()`` is perfect sensing: a setting, not a separate code path.

Layout: :class:`SensorModel` (the options compiled for one run: a :data:`SENSOR` record and
a :data:`SENSOR_JOINT` record per joint) and the sensor memory the simulator owns
(:data:`SENSOR_STATE` per joint, with the count of readings, and the delay line :data:`DELAYED`);
:func:`sense` writes the measurement (:data:`MEASUREMENT`: q, qd, qdd per joint).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from armbench.util.errors import ValidationError
from armbench.util.jit import njit

if TYPE_CHECKING:
    from armbench.model.robot import Robot

f8 = np.float64
VELOCITY_MODES = ("true", "difference", "filter", "tachometer")
POSITION_KINDS = ("incremental", "absolute", "resolver")
# the arms whose only sensors are motor encoders (velocity from differences): the SCORBOT
# paper's Eq. (11) differentiates encoder readings; the lecture's PUMA 560 has no tachometer
# encoder fault codes per sample and joint (EncoderFault.mode)
FAULT_NONE, FAULT_STUCK, FAULT_DROPPED = 0, 1, 2
SENSOR = np.dtype(
    [
        ("velocity", np.int64),  # index into VELOCITY_MODES
        ("alpha", f8),  # low-pass weight dt / (dt + tau)
        ("delay", np.int64),  # whole controller samples
        ("dt", f8),  # the controller period: sensors are read at controller samples
    ]
)
SENSOR_JOINT = np.dtype(
    [
        ("resolution", f8),  # one count [rad or m]; 0: read exactly
        ("ripple", f8),  # tachometer ripple, relative amplitude
        ("ripple_k", f8),  # ripple cycles per joint radian (cycles per motor turn x N)
    ]
)
SENSOR_STATE = np.dtype(
    [
        ("q_prev", f8),  # previous measured position (velocity by difference)
        ("v_est", f8),  # filtered velocity
        ("v_prev", f8),  # previous velocity (acceleration by difference)
        ("offset", f8),  # counts lost by an encoder fault
        ("held", f8),  # the reading a fault is stuck at
        ("last", f8),  # the last reading, before the delay line
        ("fault_prev", np.int64),
        # readings taken so far (every joint's channel is read at the same samples)
        ("started", np.bool_),
        ("count", np.int64),
    ]
)
DELAYED = np.dtype([("q", f8), ("qd", f8)])
NOISE = np.dtype([("noise_q", f8), ("noise_qd", f8)])  # per sample and joint


@dataclass(frozen=True)
class Sensors:
    """quantize: read positions through ``position`` (else exactly); position:
    "incremental", "absolute" or "resolver" (module doc); bits: per joint turn (absolute)
    or per motor turn (resolver); velocity: "true", "tachometer", "difference" or "filter";
    velocity_tau [s]; noise_q [rad], noise_qd [rad/s]: white noise standard deviations;
    tach_ripple (relative) and tach_ripple_cycles (per motor turn) of the tachometer;
    delay: whole controller samples."""

    quantize: bool = True
    velocity: Literal["true", "difference", "filter", "tachometer"] = "true"
    velocity_tau: float = 0.005
    noise_q: float = 0.0
    noise_qd: float = 0.0
    delay: int = 0
    position: Literal["incremental", "absolute", "resolver"] = "incremental"
    bits: int = 12
    tach_ripple: float = 0.0
    tach_ripple_cycles: int = 7

    def __post_init__(self) -> None:
        if self.velocity not in VELOCITY_MODES:
            raise ValidationError(
                "sensors.velocity",
                f"must be one of {', '.join(VELOCITY_MODES)}, got {self.velocity!r}",
            )
        if self.position not in POSITION_KINDS:
            raise ValidationError(
                "sensors.position",
                f"must be one of {', '.join(POSITION_KINDS)}, got {self.position!r}",
            )
        if not (isinstance(self.bits, int) and 1 <= self.bits <= 32):
            raise ValidationError("sensors.bits", f"must be an integer 1..32, got {self.bits!r}")
        if not (math.isfinite(self.tach_ripple) and 0 <= self.tach_ripple < 1):
            raise ValidationError(
                "sensors.tach_ripple", f"must be in [0, 1), got {self.tach_ripple!r}"
            )
        if not (isinstance(self.tach_ripple_cycles, int) and self.tach_ripple_cycles >= 1):
            raise ValidationError(
                "sensors.tach_ripple_cycles",
                f"must be an integer >= 1, got {self.tach_ripple_cycles!r}",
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
        """Perfect sensing: the exact angle and an ideal tachometer (a named choice)."""
        return cls(quantize=False, velocity="true")

    @classmethod
    def encoders(cls, **kw: object) -> Sensors:
        """Motor encoders only, velocity by backward differences (the SCORBOT, the PUMA)."""
        return cls(quantize=True, position="incremental", velocity="difference", **kw)  # type: ignore[arg-type]

    @classmethod
    def for_arm(cls, robot: Robot | str) -> Sensors:
        """The arm's own sensing, read from its hardware (a built-in arm's name loads it):
        motor encoders with velocity by differences where no joint has a tachometer
        (``Actuator.tachometer``: the SCORBOT-ER V plus, the PUMA 560, and every plant
        perturbed from them, which keep their actuators); otherwise encoders where the arm
        has them and an ideal tachometer."""
        if isinstance(robot, str):
            from armbench.model.robots import load

            robot = load(robot)
        acts = [a for a in robot.actuators if a is not None]
        if acts and not any(a.tachometer for a in acts):
            return cls.encoders()
        return cls()


@dataclass(frozen=True, eq=False)
class SensorModel:
    """Sensor options compiled for one run: ``spec`` (dtype SENSOR, one record) and
    ``joints`` (dtype SENSOR_JOINT, one record per joint), both read-only."""

    spec: np.ndarray
    joints: np.ndarray

    @classmethod
    def build(cls, sensors: Sensors, robot: Robot, dt: float) -> SensorModel:
        spec = np.zeros(1, SENSOR)
        spec["velocity"] = VELOCITY_MODES.index(sensors.velocity)
        spec["alpha"] = dt / (dt + sensors.velocity_tau)
        spec["delay"] = sensors.delay
        spec["dt"] = dt
        joints = np.zeros(robot.n, SENSOR_JOINT)
        for j, a in enumerate(robot.actuators):
            N = a.ratio if a is not None else 1.0
            if sensors.quantize:
                if sensors.position == "absolute":  # on the joint, bits per joint turn
                    joints["resolution"][j] = 2 * math.pi / 2**sensors.bits
                elif sensors.position == "resolver":  # on the motor, bits per motor turn
                    joints["resolution"][j] = 2 * math.pi / (2**sensors.bits * N)
                elif a is not None and a.encoder_counts > 0:
                    joints["resolution"][j] = 1.0 / a.counts_per_joint_rad
            if sensors.velocity == "tachometer":
                joints["ripple"][j] = sensors.tach_ripple
                joints["ripple_k"][j] = sensors.tach_ripple_cycles * N
        spec.setflags(write=False)
        joints.setflags(write=False)
        return cls(spec, joints)


@njit
def sense(spec, joints, q, qd, inputs, state, delayed, y):  # pragma: no cover - numba
    """Read the sensors on the true ``q``, ``qd`` (one controller sample) into the
    measurement ``y`` (records with the fields of MEASUREMENT): quantize to one count, add
    the noise (``inputs``: this sample's records, fields of NOISE and ``encoder_fault``),
    apply an encoder fault code per joint, pass the delay line, then estimate the velocity
    (true, difference or filter) and the acceleration (difference of the velocity).
    ``spec``, ``joints`` and ``state`` are records with the fields of SENSOR, SENSOR_JOINT
    and SENSOR_STATE."""
    S = spec[0]
    n = q.shape[0]
    mode, alpha, delay, dt = S.velocity, S.alpha, S.delay, S.dt
    started = state[0].started  # the same on every joint
    count = state[0].count
    slot = count % (delay + 1)
    for j in range(n):
        st = state[j]
        qm = q[j]
        res = joints[j].resolution
        if res > 0.0:
            qm = math.floor(qm / res + 0.5) * res
        qm += inputs[j].noise_q
        code = inputs[j].encoder_fault
        if code != FAULT_NONE:
            if st.fault_prev == FAULT_NONE:
                st.held = st.last if started else qm
            # dropped counts stay lost: the reading carries on from the held value
            st.offset = qm - st.held if code == FAULT_DROPPED else 0.0
            qm = st.held
        else:
            qm -= st.offset
        st.fault_prev = code
        st.last = qm
        delayed[slot, j].q = qm
        rip = joints[j].ripple
        if rip != 0.0:  # tachometer commutator ripple at the motor angle
            delayed[slot, j].qd = qd[j] * (1.0 + rip * math.sin(joints[j].ripple_k * q[j]))
        else:
            delayed[slot, j].qd = qd[j]
    src = (count - delay) % (delay + 1) if count >= delay else 0
    for j in range(n):
        st = state[j]
        qm = delayed[src, j].q
        if mode == 0 or mode == 3:  # ideal tachometer, or tachometer with ripple
            v = delayed[src, j].qd + inputs[j].noise_qd
        else:
            d = (qm - st.q_prev) / dt if started else delayed[src, j].qd
            v = d if mode == 1 else (st.v_est + alpha * (d - st.v_est) if started else d)
            st.v_est = v
            v += inputs[j].noise_qd
        y[j].qdd = (v - st.v_prev) / dt if started else 0.0
        y[j].q = qm
        y[j].qd = v
        st.v_prev = v
        st.q_prev = qm
    for j in range(n):
        state[j].started = True
        state[j].count = count + 1
