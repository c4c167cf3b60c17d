"""The sampled-data closed loop: one simulator for every controller.

Every ``Ts`` seconds the controller reads the *measurement* (sensors: quantization, velocity
estimate, noise, delay, faults) and the reference, and returns its command, which is held
(zero-order hold) while the plant (:mod:`armbench.sim.plant`) is integrated with fixed-step
RK4 sub-steps. A controller slower than the loop (``controller.Ts`` a multiple of ``Ts``)
is called every ``controller.Ts / Ts`` samples and its command held in between.

Data flows one way: :class:`Scenario` (immutable, validated) -> :func:`simulate` (a
:class:`armbench.sim.loop.SimModel` and :class:`~armbench.sim.loop.SimData`, run by
:func:`armbench.sim.loop.run`) -> :class:`armbench.sim.result.Result`. A controller with a compiled
step runs the whole loop in one compiled call; any other is called from Python once per
controller sample. Both paths share one kernel.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from armbench.control.base import Controller, SimContext
from armbench.model.chain import ArmSketch
from armbench.model.robot import Robot
from armbench.motion.trajectory import Trajectory
from armbench.sim import loop
from armbench.sim.environment import (
    ContactWarning,
    Environment,
    check_accurate,
    check_friction,
    check_stable,
    effective_mass,
)
from armbench.sim.events import Event
from armbench.sim.force_sensor import ForceSensor
from armbench.sim.plant import PlantOptions
from armbench.sim.result import Result
from armbench.sim.sensors import Sensors
from armbench.util.errors import ArmbenchError, ValidationError
from armbench.util.records import field_names


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a run.

    robot: the true arm (the plant); controller: the law under test (carries its own
    model); reference: a joint-space Trajectory; duration [s]; Ts: loop period [s]
    (default: the controller's period); plant/sensors options (sensors default: the arm's own,
    ``Sensors.for_arm``: encoders only on the SCORBOT and PUMA 560); events; q0, qd0: initial
    state (default: the reference at t = 0); seed for the sensor noise; name;
    environment: the surface the tool touches (:class:`armbench.sim.environment.Environment`,
    None: free motion) and force_sensor (:class:`armbench.sim.force_sensor.ForceSensor`), the
    wrist sensor whose reading controllers get as ``y.F``.
    """

    robot: Robot
    controller: Controller
    reference: Trajectory
    duration: float
    Ts: float | None = None
    plant: PlantOptions = field(default_factory=PlantOptions)
    sensors: Sensors | None = None
    events: tuple[Event, ...] = ()
    q0: np.ndarray | None = None
    qd0: np.ndarray | None = None
    seed: int = 0
    name: str = ""
    environment: Environment | None = None
    force_sensor: ForceSensor = field(default_factory=ForceSensor)

    def __post_init__(self) -> None:
        if self.environment is not None and not isinstance(self.environment, Environment):
            raise ValidationError("environment", "must be an armbench Environment or None")
        if not isinstance(self.force_sensor, ForceSensor):
            raise ValidationError("force_sensor", "must be an armbench ForceSensor")
        if not isinstance(self.robot, Robot):
            raise ValidationError(
                "robot", "must be an armbench Robot (see armbench.model.robots.load)"
            )
        if self.sensors is None:  # the arm's own sensing, never an ideal tachometer by accident
            object.__setattr__(self, "sensors", Sensors.for_arm(self.robot))
        if not isinstance(self.controller, Controller):
            raise ValidationError("controller", "must be an armbench Controller")
        if not isinstance(self.reference, Trajectory):
            raise ValidationError("reference", "must be an armbench.motion.trajectory.Trajectory")
        n = self.robot.n
        if self.reference.n != n:
            raise ValidationError("reference", f"has {self.reference.n} joints, the robot has {n}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValidationError(
                "duration", f"must be a positive time in s, got {self.duration!r}"
            )
        Ts = self.controller.Ts if self.Ts is None else self.Ts
        if not (math.isfinite(Ts) and Ts > 0):
            raise ValidationError("Ts", f"must be a positive period in s, got {Ts!r}")
        object.__setattr__(self, "Ts", float(Ts))
        ratio = self.controller.Ts / Ts
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValidationError(
                "controller.Ts",
                f"must be a whole multiple of the loop period Ts = {Ts:g} s, "
                f"got {self.controller.Ts:g} s",
            )
        if self.duration < Ts:
            raise ValidationError("duration", f"must be at least one period Ts = {Ts:g} s")
        try:
            self.controller.check(n)
        except ValidationError as e:
            raise ValidationError(f"controller.{e.field}", _text(e)) from e
        if self.controller.output == "voltage" and not self.robot.has_motors:
            missing = [lk.name for lk in self.robot.links if lk.actuator is None]
            raise ValidationError(
                "controller",
                f"{type(self.controller).__name__} commands motor voltage, but {self.robot.name} "
                f"has no motor on joint(s) {', '.join(missing)}",
            )
        events = tuple(self.events)
        for i, ev in enumerate(events):
            if not isinstance(ev, Event):
                raise ValidationError(f"events[{i}]", f"must be an armbench event, got {ev!r}")
            ev.check(n, self.duration, f"events[{i}]")
        object.__setattr__(self, "events", events)
        for name in ("q0", "qd0"):
            v = getattr(self, name)
            if v is not None:
                a = np.array(v, dtype=float)
                if a.shape != (n,) or not np.all(np.isfinite(a)):
                    raise ValidationError(name, f"must be {n} finite numbers, got {v!r}")
                a.setflags(write=False)
                object.__setattr__(self, name, a)

    def replace(self, **changes: Any) -> Scenario:
        return replace(self, **changes)

    @property
    def n_samples(self) -> int:
        assert self.Ts is not None  # resolved in __post_init__
        return int(round(self.duration / self.Ts))

    def memory_estimate(self) -> int:
        """About how many bytes a run and the saving of its result hold at their peak:
        the log, the schedule, the sampled reference, the Result's copies and the Parquet
        table written from it, all (samples x joints) arrays.

        Calibrated with tracemalloc on the built-in arms (PD, constant reference): the
        simulation peaked at 240-265 B per joint-sample (the log record,
        :data:`armbench.sim.loop.LOG`, is 65 B); saving adds an Arrow copy of every signal
        (112 B per joint-sample) and the writer's buffers. The estimate takes eight log
        records (520 B) per joint-sample plus 128 B per sample, about twice the
        simulation's peak (checked in ``tests/test_bad_inputs.py``).
        """
        samples = self.n_samples + 1 + loop.PREVIEW
        return samples * (self.robot.n * 8 * loop.LOG.itemsize + 128)


# --------------------------------------------------------------------------- size of a run

MEMORY_ENV = "ARMBENCH_MAX_MEMORY"
_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def _text(e: ValidationError) -> str:
    """The message of ``e`` without its field prefix."""
    msg, f = str(e), getattr(e, "field", "")
    return msg[len(f) + 2 :] if f and msg.startswith(f + ": ") else msg


def format_bytes(b: float) -> str:
    """``12.3 GiB``: a size for messages."""
    for unit in ("B", "KiB", "MiB", "GiB"):
        if abs(b) < 1024 or unit == "GiB":
            return f"{b:.0f} {unit}" if unit == "B" else f"{b:.1f} {unit}"
        b /= 1024
    return f"{b:.1f} GiB"  # pragma: no cover


def parse_bytes(text: str, field_: str = MEMORY_ENV) -> int:
    """``"8G"``, ``"512M"``, ``"1.5GiB"``, ``"2e9"``: a size in bytes (K, M, G, T are
    powers of 1024), else ValidationError naming ``field_``."""
    m = re.fullmatch(r"\s*([0-9.eE+]+)\s*([KMGT]?)(?:i?B)?\s*", str(text), re.IGNORECASE)
    try:
        value = float(m.group(1)) * _UNITS[m.group(2).upper()] if m else math.nan
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise ValidationError(field_, f"must be a size such as 8G or 512M, got {text!r}")
    return int(value)


def memory_limit() -> int:
    """The most memory one run may take [bytes]: ``$ARMBENCH_MAX_MEMORY`` when set, else
    half the machine's physical memory (4 GiB where that cannot be read)."""
    env = os.environ.get(MEMORY_ENV)
    if env:
        return parse_bytes(env)
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
    except (ValueError, OSError, AttributeError):
        return 4 * 2**30


def check_memory(scenario: Scenario, max_memory: int | str | None = None, *, runs: int = 1) -> int:
    """Refuse, before anything is allocated, a run whose :meth:`Scenario.memory_estimate`
    (times ``runs`` held at once, e.g. branches) is over the limit (``max_memory`` in
    bytes or as ``"8G"``, default :func:`memory_limit`): ValidationError on ``duration``
    with the figure and the limit. Returns the estimate."""
    need = scenario.memory_estimate() * runs
    if max_memory is None:
        limit = memory_limit()
    elif isinstance(max_memory, str):
        limit = parse_bytes(max_memory, "max_memory")
    else:
        limit = int(max_memory)
    if need > limit:
        raise ValidationError(
            "duration",
            f"a run of {scenario.duration:g} s at Ts = {scenario.Ts:g} s "
            f"({scenario.n_samples + 1:.4g} samples x {scenario.robot.n} joints) needs about "
            f"{format_bytes(need)} of memory, over the limit of {format_bytes(limit)}; "
            f"shorten the run, lengthen Ts, or raise the limit ({MEMORY_ENV}=64G, or "
            "max_memory= in Python)",
        )
    return need


def _start(sc: Scenario) -> tuple[loop.SimModel, loop.SimData, Any]:
    """The model, the data at t = 0 (first measurement taken) and the controller state."""
    robot, ctrl = sc.robot, sc.controller
    assert sc.Ts is not None and sc.sensors is not None  # resolved in __post_init__
    model = loop.build(
        robot,
        ctrl,
        sc.reference,
        duration_samples=sc.n_samples,
        Ts=sc.Ts,
        plant=sc.plant,
        sensors=sc.sensors,
        events=sc.events,
        seed=sc.seed,
        environment=sc.environment,
        force_sensor=sc.force_sensor,
        q0=sc.q0,
    )
    q0 = model.ref_q[0].copy() if sc.q0 is None else np.array(sc.q0)
    qd0 = model.ref_qd[0].copy() if sc.qd0 is None else np.array(sc.qd0)
    _check_contact(sc, model, stable=False, stacklevel=3)  # loop.build refused the unstable
    data = loop.SimData(model, q0, qd0)
    ctx = SimContext(
        n=robot.n,
        Ts=ctrl.Ts,
        q0=q0.copy(),
        qd0=qd0.copy(),
        t=np.arange(model.ref_q.shape[0]) * sc.Ts,
        ref_q=model.ref_q,
        ref_qd=model.ref_qd,
        ref_qdd=model.ref_qdd,
        ref=model.ref,
    )
    return model, data, ctrl.init_state(ctx)


def simulate(
    scenario: Scenario,
    *,
    progress: Any = None,
    compiled: bool = True,
    max_memory: int | str | None = None,
) -> Result:
    """Run the closed loop and return its :class:`~armbench.sim.result.Result`.

    Raises DivergenceError (time, joint, value) when the state leaves its bounds.
    ``progress(fraction)`` is called about every 1 % of the run when given. A controller
    with a compiled step runs the whole loop compiled; ``compiled=False`` forces the
    per-sample Python path (the same kernel, for checks: the results agree to round-off).
    A run that would need more memory than ``max_memory`` (:func:`check_memory`) is
    refused before it starts.
    """
    check_memory(scenario, max_memory)
    try:
        model, data, state = _start(scenario)
        loop.run(model, data, scenario.controller, state, model.K + 1, progress, compiled=compiled)
        return _result(scenario, model, data, state)
    except MemoryError as e:
        raise _out_of_memory(scenario) from e


def _out_of_memory(sc: Scenario) -> ArmbenchError:
    return ArmbenchError(
        f"out of memory for a run of {sc.duration:g} s ({sc.n_samples + 1:.4g} samples, "
        f"estimated {format_bytes(sc.memory_estimate())}): shorten the run or lengthen Ts"
    )


def simulate_branches(
    scenario: Scenario, branches: dict[str, Scenario], at: float, *, progress: Any = None
) -> tuple[Result, dict[str, Result]]:
    """Run ``scenario`` and, from time ``at`` on, each of ``branches`` from the very state
    (plant, sensors, controller memory) ``scenario`` reached at ``at``: what-if runs with an
    identical history, e.g. the same run with and without a disturbance, at the cost of
    the part after ``at`` only.

    A branch must be the same run up to ``at``: the same robot, controller and reference
    objects, the same options, and events with the same effect before ``at``
    (ValidationError otherwise). Returns (result of ``scenario``, {label: result}).
    """
    check_memory(scenario, runs=1 + len(branches))
    model, data, state = _start(scenario)
    k_b = int(round(at / model.Ts))
    if not 0 < k_b <= model.K:
        raise ValidationError(
            "at", f"must lie inside the run (0, {scenario.duration:g}] s, got {at!r}"
        )
    base_effect = loop.schedule_of(
        scenario.events, model.t, model.n, model.Ts, model.every
    ).effect_before(k_b)
    models = {}
    for label, sc in branches.items():
        same = (
            sc.robot is scenario.robot
            and sc.controller is scenario.controller
            and sc.reference is scenario.reference
            and (sc.duration, sc.Ts, sc.plant, sc.sensors, sc.seed, sc.force_sensor)
            == (
                scenario.duration,
                scenario.Ts,
                scenario.plant,
                scenario.sensors,
                scenario.seed,
                scenario.force_sensor,
            )
            and sc.environment == scenario.environment
            and _same(sc.q0, scenario.q0)
            and _same(sc.qd0, scenario.qd0)
        )
        if not same:
            raise ValidationError(
                f"branches[{label!r}]",
                "must share robot, controller, reference and options with the scenario "
                "(only the events may differ)",
            )
        sch = loop.schedule_of(sc.events, model.t, model.n, model.Ts, model.every)
        if sch.effect_before(k_b) != base_effect:
            raise ValidationError(
                f"branches[{label!r}].events",
                f"must act as the scenario's before the branch time {at:g} s",
            )
        models[label] = loop.with_schedule(model, sch)
        _check_contact(sc, models[label], stable=True, stacklevel=2)
    ctrl = scenario.controller
    loop.run(model, data, ctrl, state, k_b)
    out = {}
    for label, bm in models.items():
        bdata, bstate = data.copy(), ctrl.copy_state(state)
        bdata.ws.scratch["F_peak"] = data.ws.scratch["F_peak"]  # the shared history's
        loop.run(bm, bdata, ctrl, bstate, bm.K + 1)
        out[label] = _result(branches[label], bm, bdata, bstate)
    loop.run(model, data, ctrl, state, model.K + 1, progress)
    return _result(scenario, model, data, state), out


def _same(a: Any, b: Any) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))


def _result(sc: Scenario, model: loop.SimModel, data: loop.SimData, state: Any) -> Result:
    K, every, robot, ctrl = model.K, model.every, sc.robot, sc.controller
    log = data.log
    blk = {name: np.ascontiguousarray(log[name]) for name in field_names(loop.LOG)}
    cur = blk["current"]
    sat_cmd = blk["saturated"]
    sat_cur = np.zeros_like(sat_cmd)
    drive = model.plant.drive
    if drive in (loop.DRIVE_VOLTAGE, loop.DRIVE_CURRENT):
        imax = np.array([a.motor.I_max if a is not None else np.inf for a in robot.actuators])
        sat_cur = np.abs(cur) >= imax * (1 - 1e-12)
        if drive == loop.DRIVE_CURRENT:  # the current loop can also run out of supply voltage
            vmax = np.array([a.motor.V_max if a is not None else np.inf for a in robot.actuators])
            sat_cur |= np.abs(blk["voltage"]) >= vmax * (1 - 1e-12)
    if model.contact:
        _check_friction(sc, model, data, blk["q"])
        _check_liftoff(sc, model, data, blk["q"])
    return Result(
        scenario=sc,
        t=model.t.copy(),
        q=blk["q"],
        qd=blk["qd"],
        qdd=blk["qdd"],
        q_ref=model.ref_q[: K + 1].copy(),
        qd_ref=model.ref_qd[: K + 1].copy(),
        qdd_ref=model.ref_qdd[: K + 1].copy(),
        q_meas=blk["q_meas"],
        command=blk["command"],
        tau=blk["tau"],
        voltage=blk["voltage"],
        current=cur,
        disturbance=np.ascontiguousarray(model.schedule["tau_ext"]),
        saturated=sat_cmd | sat_cur,
        controller_samples=(np.arange(K + 1) % every == 0),
        controller_stats=ctrl.stats(state),
        contact=_contact(model, data),
        arm=ArmSketch.of(sc.robot),
    )


def _contact(model: loop.SimModel, data: loop.SimData) -> dict[str, np.ndarray]:
    if not model.contact:
        return {}
    c = data.clog[: model.K + 1]  # the last row is the sensor's current reading
    out = {name: np.ascontiguousarray(c[name]) for name in ("F", "F_meas", "x", "depth")}
    out["F_peak"] = np.array(data.ws.scratch["F_peak"][0])  # over every RK4 stage
    return out


# ------------------------------------------------------------------ contact checks


def _environments(model: loop.SimModel) -> dict[int, tuple[int, Environment]]:
    """The environment states a run uses: table row -> (first sample, Environment)."""
    index = model.schedule["env"][: model.K + 1, 0]
    rows, first = np.unique(index, return_index=True)
    table = model.spec["env_table"][0]
    pairs = zip(rows.tolist(), first.tolist(), strict=True)
    return {i: (k, Environment.from_row(table[i])) for i, k in pairs}


def _where(k: int) -> str:
    """The field a check of the environment state in force from sample k names."""
    return "environment" if k == 0 else "events"


def _check_contact(sc: Scenario, model: loop.SimModel, *, stable: bool, stacklevel: int) -> None:
    """Each environment state of the run against the RK4 step at the start configuration:
    refused when unstable (``stable``: where loop.build has not checked it), a
    ContactAccuracyWarning when inaccurate (:mod:`armbench.sim.environment`), naming the
    line ``stacklevel`` frames up (the user's call of simulate)."""
    if not model.contact:
        return
    q = model.ref_q[0] if sc.q0 is None else sc.q0
    substeps = sc.plant.substeps
    for k, env in _environments(model).values():
        where = _where(k)
        if stable:
            check_stable(env, sc.robot, q, model.Ts / substeps, where)
        check_accurate(env, sc.robot, q, model.Ts, substeps, where, stacklevel=stacklevel + 1)


def _check_friction(sc: Scenario, model: loop.SimModel, data: loop.SimData, q: np.ndarray) -> None:
    """The friction's slope mu f_n / v_s at the sample where it is the largest against the
    RK4 step (:func:`armbench.sim.environment.check_friction`): f_n is only known once the
    run has pushed, so this check follows the run."""
    index = model.schedule["env"][: model.K + 1, 0]
    table = model.spec["env_table"][0]
    f_n = np.einsum("ki,ki->k", data.clog["F"][: model.K + 1], table[index, 4:7])
    slope = table[index, 9] * f_n * table[index, 10]
    k = int(np.argmax(slope))
    if not slope[k] > 0:
        return
    env = Environment.from_row(table[index[k]])
    k_env = int(np.argmax(index == index[k]))
    check_friction(
        env, sc.robot, q[k], float(f_n[k]), model.Ts, sc.plant.substeps, _where(k_env),
        stacklevel=4,
    )  # fmt: skip


def _check_liftoff(sc: Scenario, model: loop.SimModel, data: loop.SimData, q: np.ndarray) -> None:
    """ContactWarning when the tool touched the surface at a force set-point's step
    (in contact, or within TOUCH of it), left it within one natural period of the contact
    (at least LIFTOFF samples) and did not touch it again while the step held: the sign of
    the set-point is the usual suspect (f = -F, docs/force-control.md)."""
    from armbench.control.force import ForceSetpoint

    ctrl = sc.controller
    fd = getattr(ctrl, "f_d", None)
    if not isinstance(fd, ForceSetpoint):
        return
    K, Ts = model.K, model.Ts
    c = data.clog[: K + 1]
    touching = c["depth"] > -TOUCH
    held = (c["depth"] > 0) & np.any(c["F"] != 0.0, axis=1)
    table = model.spec["env_table"][0]
    index = model.schedule["env"][: K + 1, 0]
    starts = [max(0, math.ceil(t / Ts - 1e-9)) for t, _ in fd.steps]
    for i, (t, f) in enumerate(fd.steps):
        k0, k_end = starts[i], (starts[i + 1] if i + 1 < len(starts) else K + 1)
        k_end = min(k_end, K + 1)
        if not any(f) or k0 >= k_end - 1 or not touching[k0]:
            continue
        lost = np.flatnonzero(~held[k0 + 1 : k_end])
        if lost.size == 0:
            continue
        k1 = k0 + 1 + int(lost[0])
        env = Environment.from_row(table[index[k0]])
        m = effective_mass(sc.robot, q[k0], env.normal)
        period = 2 * math.pi * math.sqrt(m / env.ke) if math.isfinite(m) else 0.0
        if k1 - k0 > max(LIFTOFF, math.ceil(period / Ts)) or held[k1:k_end].any():
            continue
        warnings.warn(
            f"controller.f_d: the tool left the surface {1e3 * (k1 - k0) * Ts:.3g} ms after "
            f"the force set-point's step to f_d = {_numbers(f)} N at t = {t:g} s and did not "
            f"touch it again while the step held: the force laws control the force the tool "
            f"applies on the environment, f = -F (F the environment's force on the tool), so "
            f"pressing this surface (normal {_numbers(env.normal)}) takes "
            f"{_pressing(ctrl, env.normal)}",
            ContactWarning,
            stacklevel=4,
        )


TOUCH = 1e-6  # [m] a tool this close to the surface at a set-point step counts as touching
LIFTOFF = 5  # samples: the shortest window for a lift-off after a set-point step


def _numbers(v: Any) -> str:
    a = [float(x) for x in np.atleast_1d(v)]
    return f"{a[0]:g}" if len(a) == 1 else "(" + ", ".join(f"{x:g}" for x in a) + ")"


def _pressing(ctrl: Any, n: np.ndarray) -> str:
    """The sign of f_d that presses a surface of normal n under the law's convention."""
    d = getattr(ctrl, "direction", None)
    if d is not None and np.shape(d) == (3,):  # force-spring: f along its push direction d
        sign = ">" if float(np.dot(d, n)) < 0 else "<"
        return f"f_d {sign} 0 along its push direction d = {_numbers(d)}"
    axes = tuple(getattr(ctrl, "axes", None) or range(3))
    a = max(axes, key=lambda a: abs(n[a]))
    return f"f_d {'<' if n[a] > 0 else '>'} 0 along {'xyz'[a]}"
