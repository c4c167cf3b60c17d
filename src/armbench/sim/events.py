"""Events at given times: torque disturbances, payload grasp/release, power failures,
parameter changes, encoder faults. Events are immutable descriptions.

Each event states its own effect: ``schedule(s)`` writes it into a :class:`Schedule` on the
loop's sample grid - an external torque per sample and joint, the power on/off per sample,
an encoder fault code per sample and joint, or a change of the plant at a sample. The
simulator only reads the schedule, so a new event type is one class here (its ``kind`` is its
name in scenario files, registered in :data:`REGISTRY`, listed by :func:`kinds` and
:data:`EVENT_KINDS`) and nothing else changes.

All times are in seconds from the start of the run; joints are 0-based indices.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from armbench.sim.sensors import FAULT_DROPPED, FAULT_STUCK
from armbench.util.errors import ValidationError
from armbench.util.registry import Registry

if TYPE_CHECKING:
    from armbench.model.robot import Robot
    from armbench.sim.environment import Environment


def _finite(v: float, field_: str) -> None:
    if not (isinstance(v, int | float | np.floating | np.integer) and math.isfinite(v)):
        raise ValidationError(field_, f"must be a finite number, got {v!r}")


def _time(t: float, field_: str) -> float:
    t = float(t)
    if not math.isfinite(t) or t < 0:
        raise ValidationError(field_, f"must be a time >= 0 s, got {t!r}")
    return t


class Schedule:
    """The effect of a run's events on its sample grid (what the simulator reads).

    t: sample times (K+1,); Ts: loop period; every: loop samples per controller sample;
    tau_ext: external torque [N m or N] (K+1, n); power: True while the drive is powered
    (K+1,); encoder_fault: fault code per sample and joint (sensors.FAULT_*), (K+1, n);
    plant_changes: sample -> functions Robot -> Robot applied in order at that sample;
    environment_changes: sample -> functions Environment -> Environment (the surface moves,
    appears or changes its stiffness), applied in order from that sample on.
    """

    def __init__(self, t: np.ndarray, n: int, Ts: float, every: int):
        self.t, self.Ts, self.every = t, Ts, every
        self.tau_ext = np.zeros((t.size, n))
        self.power = np.ones(t.size, dtype=bool)
        self.encoder_fault = np.zeros((t.size, n), dtype=np.int64)
        self.plant_changes: dict[int, list[Callable[[Robot], Robot]]] = {}
        # sample -> functions Environment -> Environment (armbench.sim.environment)
        self.environment_changes: dict[int, list[Callable[[Environment], Environment]]] = {}
        # sample -> the index in the scenario's events of each change (its error names it)
        self.environment_sources: dict[int, list[int]] = {}
        self.event_index = -1  # the event being scheduled (schedule_of sets it)

    def sample(self, t: float) -> int:
        """The loop sample at time t (rounded to the grid)."""
        return int(round(t / self.Ts))

    def change_plant(self, t: float, change: Callable[[Robot], Robot]) -> None:
        self.plant_changes.setdefault(self.sample(t), []).append(change)

    def change_environment(self, t: float, change: Callable[[Environment], Environment]) -> None:
        self.environment_changes.setdefault(self.sample(t), []).append(change)
        self.environment_sources.setdefault(self.sample(t), []).append(self.event_index)

    def effect_before(self, k: int) -> tuple:
        """What acts before sample k: equal for two schedules that agree up to k."""
        return (
            self.tau_ext[:k].tobytes(),
            self.power[:k].tobytes(),
            self.encoder_fault[:k].tobytes(),
            sorted(i for i in self.plant_changes if i < k),
            sorted(i for i in self.environment_changes if i < k),
        )


#: TOML kind -> event class (armbench.util.registry): every Event subclass that names its
#: ``kind`` registers itself (Event.__init_subclass__), here, in a user's module or in an
#: outside package's module named by the entry-point group "armbench.events"
REGISTRY: Registry[type[Event]] = Registry("event kind", "armbench.events", field="kind", sort=True)


@dataclass(frozen=True)
class Event:
    t: float

    kind: ClassVar[str] = "event"

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        if "kind" in cls.__dict__:  # a kind taken by another class is refused
            REGISTRY.register(cls.kind, cls)

    def schedule(self, s: Schedule) -> None:
        """Write this event's effect into ``s`` (every event type defines it)."""
        raise NotImplementedError(f"{type(self).__name__} does not define its effect")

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
    kind: ClassVar[str] = "torque_step"

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)
        _finite(self.torque, f"{where}.torque")

    def profile(self, t: np.ndarray) -> np.ndarray:
        return np.where(t >= self.t - 1e-12, self.torque, 0.0)

    def schedule(self, s: Schedule) -> None:
        s.tau_ext[:, self.joint] += self.profile(s.t)


@dataclass(frozen=True)
class TorquePulse(_JointEvent):
    """An external torque on ``joint`` during [t, t + width)."""

    torque: float = 0.0
    width: float = 0.1
    kind: ClassVar[str] = "torque_pulse"

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)
        _finite(self.torque, f"{where}.torque")
        if not (math.isfinite(self.width) and self.width > 0):
            raise ValidationError(f"{where}.width", f"must be positive, got {self.width!r}")

    def profile(self, t: np.ndarray) -> np.ndarray:
        on = (t >= self.t - 1e-12) & (t < self.t + self.width - 1e-12)
        return np.where(on, self.torque, 0.0)

    def schedule(self, s: Schedule) -> None:
        s.tau_ext[:, self.joint] += self.profile(s.t)


@dataclass(frozen=True)
class Payload(Event):
    """Grasp (mass > 0) or release (mass = 0) a rigid payload at the tool: com in the tool
    frame [m], inertia about the com [kg m^2] (the Stanford test: a 5.4 kg cube at 0.6 s)."""

    mass: float = 0.0
    com: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[tuple[float, ...], ...] | None = None
    kind: ClassVar[str] = "payload"

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)
        if not (math.isfinite(self.mass) and self.mass >= 0):
            raise ValidationError(
                f"{where}.mass", f"must be >= 0 kg (0 releases), got {self.mass!r}"
            )

    def apply(self, robot: Robot) -> Robot:
        inertia = None if self.inertia is None else np.asarray(self.inertia, float)
        return robot.with_payload(self.mass, self.com, inertia)

    def schedule(self, s: Schedule) -> None:
        s.change_plant(self.t, self.apply)


@dataclass(frozen=True)
class PowerFailure(Event):
    """The commands are forced to zero for ``samples`` controller samples from ``t`` (zero
    volts: the amplifier shorts the armature, so back-EMF brakes; zero torque for
    torque-commanding controllers). The controller keeps running on its measurements."""

    samples: int = 1
    kind: ClassVar[str] = "power_failure"

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)
        if not (isinstance(self.samples, int | np.integer) and self.samples >= 1):
            raise ValidationError(
                f"{where}.samples", f"must be an integer >= 1, got {self.samples!r}"
            )

    def end(self, controller_Ts: float) -> float:
        """When the power returns [s]: ``samples`` controller periods after ``t``."""
        return self.t + self.samples * controller_Ts

    def schedule(self, s: Schedule) -> None:
        k0 = s.sample(self.t)
        s.power[k0 : k0 + self.samples * s.every] = False


@dataclass(frozen=True)
class ParameterChange(Event):
    """From ``t`` on the plant is ``robot`` (same joints), e.g. a changed friction or link."""

    robot: Robot | None = field(default=None, compare=False)
    kind: ClassVar[str] = "parameter_change"

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)
        if self.robot is None or self.robot.n != n:
            raise ValidationError(f"{where}.robot", f"must be a Robot with {n} joints")

    def schedule(self, s: Schedule) -> None:
        new = self.robot
        assert new is not None  # check() refused a change without a robot
        s.change_plant(self.t, lambda _robot: new)


@dataclass(frozen=True)
class EncoderFault(_JointEvent):
    """The encoder of ``joint`` fails for ``duration`` seconds from ``t``: its reading stays
    at the last value. ``mode="stuck"``: the reading is right again after the window (a
    frozen read-out); ``mode="dropped"``: the counts of the motion during the window are lost
    for good, as on an incremental encoder that misses pulses, so the reading keeps that
    offset afterwards. The plant is untouched; the controller sees the fault."""

    duration: float = 0.1
    mode: str = "stuck"
    kind: ClassVar[str] = "encoder_fault"

    def check(self, n: int, duration: float, where: str) -> None:
        super().check(n, duration, where)
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValidationError(
                f"{where}.duration", f"must be a positive time in s, got {self.duration!r}"
            )
        if self.mode not in ("stuck", "dropped"):
            raise ValidationError(
                f"{where}.mode", f"must be 'stuck' or 'dropped', got {self.mode!r}"
            )

    def schedule(self, s: Schedule) -> None:
        k0, k1 = s.sample(self.t), s.sample(self.t + self.duration)
        code = FAULT_STUCK if self.mode == "stuck" else FAULT_DROPPED
        s.encoder_fault[k0:k1, self.joint] = code


@dataclass(frozen=True)
class EnvironmentChange(Event):
    """From ``t`` on the environment (:class:`armbench.sim.environment.Environment`) changes:
    each field given replaces the current one - ``point`` (the surface moves), ``normal``,
    ``ke``/``be`` (stiffness, damping), ``mu``, ``present`` (the surface appears or goes).
    A run without an environment starts with an absent one, so a surface may appear."""

    point: tuple[float, float, float] | None = None
    normal: tuple[float, float, float] | None = None
    ke: float | None = None
    be: float | None = None
    mu: float | None = None
    present: bool | None = None
    kind: ClassVar[str] = "environment"

    def _changes(self) -> dict:
        names = ("point", "normal", "ke", "be", "mu", "present")
        return {f: getattr(self, f) for f in names if getattr(self, f) is not None}

    def check(self, n: int, duration: float, where: str) -> None:
        from armbench.sim.environment import Environment

        super().check(n, duration, where)
        if not self._changes():
            raise ValidationError(where, "an environment event must change at least one field")
        try:
            Environment(**self._changes())
        except ValidationError as exc:
            msg = str(exc).split(": ", 1)[-1]
            raise ValidationError(f"{where}.{exc.field.split('.')[-1]}", msg) from None

    def change(self, env: Environment) -> Environment:
        """The environment after this event (``apply`` is kept for plant changes)."""
        return env.replace(**self._changes())

    def schedule(self, s: Schedule) -> None:
        s.change_environment(self.t, self.change)


#: TOML kind -> event class, sorted: a read-only live view of :data:`REGISTRY` (the
#: kinds registered so far; :func:`kinds` loads the entry points first)
EVENT_KINDS: Mapping[str, type[Event]] = REGISTRY.view()


def kinds() -> dict[str, type[Event]]:
    """Every event kind, sorted: TOML kind -> class (outside packages' entry points of
    group ``armbench.events`` loaded first)."""
    return REGISTRY.items()


def get(kind: str, field: str = "kind") -> type[Event]:
    """The event class of TOML ``kind``; an unknown one is a ValidationError at ``field``
    that lists the known kinds."""
    return REGISTRY.get(kind, field=field)
