"""The sampled-data loop as Model and Data (MuJoCo's mjModel/mjData, Pinocchio's Model/Data).

:class:`SimModel` is everything constant about one run - the plant (:mod:`armbench.sim.plant`),
the sensors (:mod:`armbench.sim.sensors`), the event schedule (:mod:`armbench.sim.events`), the
reference and the noise on the loop grid, the log layout - frozen and built once by
:func:`build`. :class:`SimData` is everything that changes: the plant state, the sensor
memory, the measurement, the command and the log, all named records. One sample is
:func:`step` (``step(model, data, u)``: hold ``u`` over the sample, integrate, log, read the
sensors at the next sample); :func:`run` advances a whole stretch, either calling a Python
controller once per controller sample or, when the controller supplies a compiled step
(:class:`armbench.control.base.CompiledStep`), in one compiled call with no Python per
sample. Both paths run the same kernel, :func:`_advance`.

Per loop sample k (period Ts, the controller every ``every`` samples)::

    command   u_k (zero while the power is off), held over [t_k, t_k+1); with a computation
              delay (PlantOptions.compute_delay = 1) the u computed at t_{k-1}
    log[k]    q, qd (state at t_k), qdd, tau, voltage, current (plant at t_k), command,
              q_meas (what the controller saw), saturated (|command| above its limit)
    plant     RK4 over [t_k, t_k+1) with the external torque of sample k
    sensors   read at t_k+1 when k+1 is a controller sample (else the reading is held)
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from armbench.control.base import CompiledStep, Controller, Measurement, Reference
from armbench.control.kernel import MEASUREMENT, reference_table
from armbench.model.robot import Robot
from armbench.sim.environment import (
    ENV_WIDTH,
    MAX_ENVIRONMENTS,
    MAX_JOINTS,
    Environment,
    check_stable,
    contact_force,
    tool_kinematics,
)
from armbench.sim.events import Schedule
from armbench.sim.force_sensor import CONTACT_LOG, FORCE_SENSOR, ForceSensor, sense_force
from armbench.sim.plant import (
    DRIVE_CURRENT,
    DRIVE_TORQUE,
    DRIVE_VOLTAGE,
    JOINT,
    PLANT,
    STATE,
    PlantModel,
    PlantOptions,
    Workspace,
    initial_motor_state,
    plant_step,
)
from armbench.sim.sensors import (
    DELAYED,
    NOISE,
    SENSOR,
    SENSOR_JOINT,
    SENSOR_STATE,
    SensorModel,
    Sensors,
    sense,
)
from armbench.util.errors import DivergenceError, ValidationError
from armbench.util.jit import bind, njit
from armbench.util.records import field_names

f8 = np.float64
# the run's scalar settings: the plant's, the sensors' and the loop's, one record
SPEC = np.dtype(
    PLANT.descr
    + SENSOR.descr
    + [("Ts", f8), ("every", np.int64), ("K", np.int64)]
    # contact runs: the force sensor and the run's environment states (Environment.row)
    + FORCE_SENSOR.descr
    + [("env_table", f8, (MAX_ENVIRONMENTS, ENV_WIDTH))]
)
# per joint: the true arm, its sensor, the command limit of the saturation flag
JOINTS = np.dtype(JOINT.descr + SENSOR_JOINT.descr + [("command_limit", f8)])
# per joint, what changes: plant state, sensor memory, the command a computation delay holds
JOINT_DATA = np.dtype(STATE.descr + SENSOR_STATE.descr + [("u_held", f8)])
# one record per sample and joint
LOG = np.dtype(
    [(name, f8) for name in ("q", "qd", "qdd", "tau", "voltage", "current", "command", "q_meas")]
    + [("saturated", np.bool_)]
)
# per sample and joint, what comes from outside the loop: the events' schedule, sensor noise
SCHEDULE = np.dtype(
    [("tau_ext", f8), ("power", np.bool_), ("encoder_fault", np.int64)]
    + NOISE.descr
    + [("env", np.int64)]  # the row of spec.env_table in force at this sample
)
PREVIEW = 256  # reference samples past the end, for predictive controllers

# status codes of the kernel
OK = -1


def _merge(dtype: np.dtype, *parts: np.ndarray) -> np.ndarray:
    """One record array of ``dtype`` holding the fields of ``parts`` (same length)."""
    out = np.zeros(parts[0].shape, dtype)
    for part in parts:
        for name in field_names(part.dtype):
            out[name] = part[name]
    return out


def drive_for(controller: Controller, robot: Robot) -> int:
    """How the controller's command reaches the joints of ``robot``."""
    if controller.output == "voltage":
        return DRIVE_VOLTAGE
    return DRIVE_CURRENT if robot.has_motors else DRIVE_TORQUE


@dataclass(frozen=True, eq=False)
class SimModel:
    """Everything constant about a run, with named fields (arrays read-only).

    n, K (samples K + 1), Ts, every (loop samples per controller sample); spec (dtype SPEC,
    one record); joints (dtype JOINTS, one record per joint: the true arm at t = 0, its
    sensors, the command limit); plant (the PlantModel at t = 0); sensors; delay [samples];
    schedule (K+1, n) dtype SCHEDULE (the events' effect and the sensor noise per sample and
    joint); ref_q/ref_qd/ref_qdd (K+1+PREVIEW, n) and the same as one record table ``ref``
    (:data:`armbench.control.kernel.REFERENCE`, what a compiled law reads); t (K+1,);
    plant_changes: sample -> changes of the plant.
    """

    n: int
    K: int
    Ts: float
    every: int
    spec: np.ndarray
    joints: np.ndarray
    plant: PlantModel
    sensors: SensorModel
    delay: int
    schedule: np.ndarray
    t: np.ndarray
    ref_q: np.ndarray
    ref_qd: np.ndarray
    ref_qdd: np.ndarray
    ref: np.ndarray
    plant_changes: dict[int, tuple[Callable[[Robot], Robot], ...]]
    environment: Environment | None = None  # at t = 0 (contact runs; changes by events)
    force_sensor: ForceSensor | None = None
    contact: bool = False
    seed: int = 0


class SimData:
    """Everything that changes during a run: ``k`` (next sample), ``joints`` (the per-joint
    model now, after any plant change), ``plant`` (the PlantModel now), ``state`` (dtype
    JOINT_DATA: plant state q, qd, i and sensor memory, per joint), ``delayed``
    (sensor), the measurement ``y``, the command ``u``, the ``log`` (K+1, n) dtype LOG, and
    the kernels' workspace ``ws``. Contact runs: ``clog`` (K+2,) dtype CONTACT_LOG (true
    contact force, tool point, penetration, force-sensor memory and reading per sample; the
    last row holds the current reading) and ``yF``, a view of that reading, which the
    controller sees as ``y.F`` (one kernel argument for both: the Python path's dispatch
    stays as cheap as without contact)."""

    __slots__ = (
        "k", "joints", "plant", "state", "delayed", "meas", "y", "u", "log", "ws",
        "clog", "yF",
    )  # fmt: skip

    def __init__(self, model: SimModel, q0: np.ndarray, qd0: np.ndarray):
        n = model.n
        self.k = 0
        self.joints, self.plant = model.joints, model.plant
        self.state = np.zeros(n, JOINT_DATA)
        self.state["q"], self.state["qd"] = q0, qd0
        self.state["qm"], self.state["qmd"] = initial_motor_state(model.plant, q0, qd0)
        self.delayed = np.zeros((model.delay + 1, n), DELAYED)
        self.meas = np.zeros(n, MEASUREMENT)
        self.clog = np.zeros(model.K + 2 if model.contact else 1, CONTACT_LOG)
        self.yF = self.clog["F_meas"][-1]
        if model.contact:
            fs = model.force_sensor
            assert fs is not None  # contact runs carry their sensor
            self.clog["noise"][: model.K + 1] = fs.noise_table(model.K, model.seed)
        self.y = _measurement(self.meas, self.yF)
        self.u = np.zeros(n)
        self.log = np.zeros((model.K + 1, n), LOG)
        self.log["q"][0], self.log["qd"][0] = q0, qd0
        self.ws = Workspace(n)
        _sense_and_log(
            0, model.spec, self.joints, model.schedule, self.state, self.delayed,
            self.meas, self.log,
        )  # fmt: skip
        if model.contact:
            _sense_contact(
                0, model.spec, self.joints, model.schedule, self.state, self.ws.scratch,
                self.clog,
            )  # fmt: skip

    def copy(self) -> SimData:
        """An independent copy (for branching a run)."""
        new = object.__new__(SimData)
        new.k, new.joints, new.plant = self.k, self.joints, self.plant
        for name in ("state", "delayed", "meas", "u", "log", "clog"):
            setattr(new, name, getattr(self, name).copy())
        new.yF = new.clog["F_meas"][-1]
        new.y = _measurement(new.meas, new.yF)
        new.ws = Workspace(self.state.size)
        return new


def _measurement(meas: np.ndarray, yF: np.ndarray) -> Measurement:
    """The controller's view of the measurement record (views, overwritten every sample)."""
    return Measurement(q=meas["q"], qd=meas["qd"], qdd=meas["qdd"], F=yF)


def schedule_of(events: tuple, t: np.ndarray, n: int, Ts: float, every: int) -> Schedule:
    s = Schedule(t, n, Ts, every)
    for i, ev in enumerate(events):
        s.event_index = i
        ev.schedule(s)
    return s


def _environments(env0: Environment | None, sch: Schedule) -> tuple[np.ndarray, list, list[str]]:
    """The environment in force at each sample, as an index (K+1,) into the list of the
    run's distinct environment states (the initial one, then one per change), and the
    field each state comes from (``environment``, ``events[i]``: the last change of it)."""
    env = env0 if env0 is not None else Environment(present=False)
    states, index = [env], np.zeros(sch.t.size, np.int64)
    where = ["environment"]
    for k in sorted(sch.environment_changes):
        for change in sch.environment_changes[k]:
            env = change(env)
        states.append(env)
        index[k:] = len(states) - 1
        src = sch.environment_sources.get(k, [-1])[-1]
        where.append(f"events[{src}]" if src >= 0 else "events")
    if len(states) > MAX_ENVIRONMENTS:
        raise ValidationError(
            "events", f"at most {MAX_ENVIRONMENTS - 1} environment changes, got {len(states) - 1}"
        )
    return index, states, where


def _schedule_table(sch: Schedule, noise: np.ndarray, env: np.ndarray | None = None) -> np.ndarray:
    table = np.zeros(sch.tau_ext.shape, SCHEDULE)
    if env is not None:
        table["env"] = env[:, None]
    table["tau_ext"] = sch.tau_ext
    table["power"] = sch.power[:, None]
    table["encoder_fault"] = sch.encoder_fault
    for name in field_names(NOISE):
        table[name] = noise[name]
    table.setflags(write=False)
    return table


def with_schedule(model: SimModel, sch: Schedule) -> SimModel:
    """The same run (same noise) under another event schedule (branches of a run)."""
    if sch.environment_changes and not model.contact:
        raise ValidationError("events", "environment events need a run with contact (environment)")
    env = None
    spec = model.spec
    if model.contact:
        env, states, _ = _environments(model.environment, sch)
        spec = model.spec.copy()
        _fill_env_table(spec, states)
        spec.setflags(write=False)
    return replace(
        model,
        spec=spec,
        schedule=_schedule_table(sch, model.schedule[list(field_names(NOISE))], env),
        plant_changes={k: tuple(v) for k, v in sch.plant_changes.items()},
    )


def _fill_env_table(spec: np.ndarray, states: list) -> None:
    spec["env_table"] = 0.0
    for i, e in enumerate(states):
        spec["env_table"][0, i] = e.row()


def build(
    robot: Robot,
    controller: Controller,
    reference: Any,
    *,
    duration_samples: int,
    Ts: float,
    plant: PlantOptions,
    sensors: Sensors,
    events: tuple,
    seed: int,
    environment: Environment | None = None,
    force_sensor: ForceSensor | None = None,
    q0: np.ndarray | None = None,
) -> SimModel:
    """The SimModel of a run (called by :func:`armbench.sim.simulate.simulate`). With an
    ``environment`` (or environment events) the run has contact: the environment's force
    on the tool enters the plant as J^T F, the ``force_sensor`` reads it, and each
    environment state is checked against the RK4 step at ``q0`` (too stiff: refused, the
    stable limit named, :func:`armbench.sim.environment.check_stable`)."""
    n, K = robot.n, duration_samples
    every = int(round(controller.Ts / Ts))
    t = np.arange(K + 1) * Ts
    rq, rqd, rqdd = reference.evaluate(np.arange(K + 1 + PREVIEW) * Ts)
    drive = drive_for(controller, robot)
    pm = PlantModel.build(robot, drive, plant, Ts)
    sm = SensorModel.build(sensors, robot, Ts * every)
    if drive == DRIVE_VOLTAGE:
        limit = np.array([a.motor.V_max if a is not None else np.inf for a in robot.actuators])
    elif drive == DRIVE_TORQUE:
        limit = np.asarray(robot.tau_max, float).copy()
    else:  # torque through the current loop: saturation is seen on the current
        limit = np.full(n, np.inf)
    sch = schedule_of(events, t, n, Ts, every)
    rng = np.random.default_rng(seed)
    noise = np.zeros((K + 1, n), NOISE)
    if sensors.noise_q > 0:
        noise["noise_q"] = rng.normal(0.0, sensors.noise_q, (K + 1, n))
    if sensors.noise_qd > 0:
        noise["noise_qd"] = rng.normal(0.0, sensors.noise_qd, (K + 1, n))
    contact = environment is not None or bool(sch.environment_changes)
    env_index: Any = None
    states: list[Any] = []
    if contact:
        if robot.n > MAX_JOINTS:
            raise ValidationError(
                "environment", f"contact supports arms of up to {MAX_JOINTS} joints"
            )
        env_index, states, wheres = _environments(environment, sch)
        q_chk = rq[0] if q0 is None else np.asarray(q0, float)
        for e, where in zip(states, wheres, strict=True):
            check_stable(e, robot, q_chk, Ts / plant.substeps, where)
    table = _schedule_table(sch, noise, env_index)
    spec = _merge(SPEC, pm.spec, sm.spec)
    spec["Ts"], spec["every"], spec["K"] = Ts, every, K
    force_sensor = force_sensor if force_sensor is not None else ForceSensor()
    if contact:
        spec["contact"] = True
        fs = force_sensor.spec(Ts * every)
        spec["fs_alpha"], spec["fs_resolution"] = fs["fs_alpha"], fs["fs_resolution"]
        _fill_env_table(spec, states)
    cl = np.zeros(n, [("command_limit", f8)])
    cl["command_limit"] = limit
    joints = _merge(JOINTS, pm.joints, sm.joints, cl)
    for a in (spec, joints, t, rq, rqd, rqdd):
        a.setflags(write=False)
    return SimModel(
        n=n,
        K=K,
        Ts=Ts,
        every=every,
        spec=spec,
        joints=joints,
        plant=pm,
        sensors=sm,
        delay=sensors.delay,
        schedule=table,
        t=t,
        ref_q=rq,
        ref_qd=rqd,
        ref_qdd=rqdd,
        ref=reference_table(rq, rqd, rqdd),
        plant_changes={k: tuple(v) for k, v in sch.plant_changes.items()},
        environment=environment,
        force_sensor=force_sensor,
        contact=contact,
        seed=seed,
    )


# ------------------------------------------------------------------ kernels
# ``spec``, ``joints`` and ``state`` are the merged records (SPEC, JOINTS, JOINT_DATA): the
# plant and sensor kernels read the fields they need from them by name.


@njit
def _sense_and_log(k, spec, joints, sched, state, delayed, y, log):  # pragma: no cover
    """Read the sensors at sample k if it is a controller sample (else hold), log q_meas.
    On a realistic plant the sensors sit on the motor side (qm, qmd: the encoder is on the
    motor shaft, before backlash and belt)."""
    if k % spec[0].every == 0:
        if spec[0].realistic:
            sense(spec, joints, state.qm, state.qmd, sched[k], state, delayed, y)
        else:
            sense(spec, joints, state.q, state.qd, sched[k], state, delayed, y)
    row = log[k]
    for j in range(y.size):
        row[j].q_meas = y[j].q


@njit
def _sample(k, spec, joints, sched, state, delayed, y, log, work, scratch, clog, u):  # noqa: E501  # pragma: no cover - numba
    """One loop sample k with the command u (module doc). Returns OK, a joint j >= 0 whose
    state diverged over the sample, or -2 - j when joint j's command is not finite."""
    n = u.size
    row = log[k]
    on = sched[k, 0].power
    delay = spec[0].compute_delay
    for j in range(n):
        if not math.isfinite(u[j]):
            return -2 - j
        v = u[j]
        if delay:  # the command computed now is applied at the next sample
            v = state[j].u_held
            state[j].u_held = u[j]
        row[j].command = v if on else 0.0
    cmd = row.command
    # the plant writes its outputs (qdd, tau, voltage, current) into the log row
    if k == spec[0].K:  # log the final sample without integrating past the end
        plant_step(joints, spec, state, cmd, sched[k].tau_ext, row, 0, work, scratch)
        return OK
    for j in range(n):
        row[j].saturated = abs(cmd[j]) > joints[j].command_limit
    if spec[0].contact:
        _load_env(spec, sched, k, scratch)
    bad = plant_step(
        joints, spec, state, cmd, sched[k].tau_ext, row, spec[0].substeps, work, scratch
    )
    if bad >= 0:
        return bad
    nxt = log[k + 1]
    for j in range(n):
        nxt[j].q = state[j].q
        nxt[j].qd = state[j].qd
    _sense_and_log(k + 1, spec, joints, sched, state, delayed, y, log)
    if spec[0].contact:
        _sense_contact(k + 1, spec, joints, sched, state, scratch, clog)
    return OK


@njit
def _load_env(spec, sched, k, scratch):  # pragma: no cover - numba
    """This sample's environment row into the plant's scratch (contact runs)."""
    row = spec[0].env_table[sched[k, 0].env]
    env = scratch[0].env
    for a in range(row.size):
        env[a] = row[a]


@njit
def _sense_contact(k, spec, joints, sched, state, scratch, clog):  # pragma: no cover
    """The contact at sample k (contact runs): the true force on the tool, the tool point
    and the penetration into ``clog[k]``; at a controller sample the wrist force sensor's
    reading (armbench.sim.force_sensor) into ``clog[k].F_meas`` and the current reading (the
    last row of ``clog``), else the reading held."""
    _load_env(spec, sched, k, scratch)
    sc = scratch[0]
    tool_kinematics(joints, spec[0].tool_p, state.q, state.qd, sc.xt, sc.vt, sc.Jc)
    row = clog[k]
    row.depth = contact_force(sc.env, sc.xt, sc.vt, row.F)
    for a in range(3):
        row.x[a] = sc.xt[a]
    S = spec[0]
    if k % S.every == 0:
        yF = clog[clog.shape[0] - 1].F_meas
        sense_force(S.fs_alpha, S.fs_resolution, row, clog[k - 1 if k > 0 else 0], k > 0, yF)
    else:
        prev = clog[k - 1]
        for a in range(3):
            row.filt[a] = prev.filt[a]
            row.F_meas[a] = prev.F_meas[a]


@njit
def _advance_python(spec, joints, sched, state, delayed, y, log, work, scratch, clog, u, k0,
                    k1):  # fmt: skip  # noqa: E501  # pragma: no cover - numba
    """Samples k0 .. k1 - 1 with the command ``u`` of a Python controller held. Returns
    (status, k) as _sample, k the sample where it stopped."""
    for k in range(k0, k1):
        status = _sample(k, spec, joints, sched, state, delayed, y, log, work, scratch, clog, u)
        if status != OK:
            return status, k
    return OK, k1


@njit
def _sample_python(spec, joints, sched, state, delayed, y, log, work, scratch, clog, u,
                   k):  # fmt: skip  # noqa: E501  # pragma: no cover - numba
    """One sample k with the command of a Python controller (the lean entry of the
    every-sample Python path: one int back)."""
    return _sample(k, spec, joints, sched, state, delayed, y, log, work, scratch, clog, u)


def _advance_with(spec, joints, sched, state, delayed, y, log, work, scratch, clog, u,
                  k0, k1, ref, params, cstate):  # fmt: skip  # noqa: E501  # pragma: no cover - numba
    """Samples k0 .. k1 - 1 with a controller's compiled step ``fn`` called at each
    controller sample (CompiledStep). Returns (status, k) as _advance_python.

    A template: ``fn`` is not an argument but a global bound per step function by
    :func:`compiled_kernel` (a function argument would key numba's cache on the function
    object, so no process could reuse another's machine code)."""
    Ts, every = spec[0].Ts, spec[0].every
    Tc = Ts * every
    yF = clog[clog.shape[0] - 1].F_meas
    for k in range(k0, k1):
        if k % every == 0:
            fn(params, cstate, k, k * Ts, Tc, y, yF, ref[k:], u)  # noqa: F821
        status = _sample(k, spec, joints, sched, state, delayed, y, log, work, scratch, clog, u)
        if status != OK:
            return status, k
    return OK, k1


def compiled_kernel(fn: Any) -> Any:
    """The whole-run kernel for the compiled step ``fn``: :func:`_advance_with` with ``fn``
    bound (:func:`armbench.util.jit.bind`)."""
    return bind(_advance_with, fn=fn)


# ------------------------------------------------------------------ drivers


def _kernel_args(model: SimModel, data: SimData) -> tuple:
    """The arguments every kernel call shares (spec .. scratch): built once per run and again
    after a plant change, so a sample costs one tuple, not a dozen attribute lookups."""
    ws = data.ws
    return (
        model.spec, data.joints, model.schedule, data.state, data.delayed,
        data.meas, data.log, ws.work, ws.scratch, data.clog,
    )  # fmt: skip


def _call(model: SimModel, data: SimData, k0: int, k1: int, cs: CompiledStep | None):
    args = _kernel_args(model, data)
    if cs is None:
        return _advance_python(*args, data.u, k0, k1)
    return compiled_kernel(cs.fn)(*args, data.u, k0, k1, model.ref, cs.params, cs.state)


def _raise(model: SimModel, data: SimData, status: int, k: int, output: str) -> None:
    """DivergenceError for a kernel status (time, joint, quantity, value, bound)."""
    if status <= -2:
        j = -2 - status
        raise DivergenceError(float(model.t[k]), j, f"{output} command", float(data.u[j]))
    j = status
    pos_ok = math.isfinite(data.state["q"][j])
    val = data.state["qd"][j] if pos_ok else data.state["q"][j]
    raise DivergenceError(
        float(model.t[k + 1]),
        j,
        "speed" if pos_ok else "position",
        float(val),
        float(data.joints["max_speed"][j]),
    )


def _apply_changes(model: SimModel, data: SimData, k: int) -> None:
    robot = data.plant.robot
    for change in model.plant_changes[k]:
        robot = change(robot)
    data.plant = data.plant.with_robot(robot)
    joints = data.joints.copy()
    for name in field_names(JOINT):
        joints[name] = data.plant.joints[name]
    joints.setflags(write=False)
    data.joints = joints


def step(model: SimModel, data: SimData, u: np.ndarray) -> None:
    """One loop sample with the command ``u`` held: log sample ``data.k``, integrate the
    plant to the next sample and read the sensors there (DivergenceError when the state
    leaves its bounds). ``u`` is a float array of length n."""
    k = data.k
    if k > model.K:
        raise ValidationError("step", f"the run has ended (sample {k} of {model.K})")
    if k in model.plant_changes:
        _apply_changes(model, data, k)
    u = np.ascontiguousarray(u, dtype=float)
    if u.shape != (model.n,):
        raise ValidationError("u", f"must be {model.n} numbers, got shape {u.shape}")
    data.u = u
    status, k_next = _call(model, data, k, k + 1, None)
    if status != OK:
        _raise(model, data, status, k_next, "the")
    data.k = k_next


def run(
    model: SimModel,
    data: SimData,
    controller: Controller,
    state: Any,
    k_end: int,
    progress: Callable[[float], Any] | None = None,
    *,
    compiled: bool = True,
) -> None:
    """Advance ``data`` from sample ``data.k`` up to (not including) ``k_end`` under
    ``controller`` (``k_end = K + 1`` finishes the run). Uses the controller's compiled
    step when it has one and ``compiled`` is True (whole stretches in one compiled call),
    else calls its Python ``step`` once per controller sample."""
    K, every, n = model.K, model.every, model.n
    k = data.k
    cs = controller.compiled_step(state) if compiled else None
    changes = model.plant_changes
    chunk = max(1, K // 100) if progress is not None else K + 1
    if cs is not None:
        data.u = np.zeros(n)
        while k < k_end:
            if k in changes:
                _apply_changes(model, data, k)
            stop = min(k_end, k + chunk, *(c for c in changes if c > k), k_end)
            if progress is not None:
                progress(k / (K + 1))
            status, k_next = _call(model, data, k, stop, cs)
            if status != OK:
                data.k = k_next
                _raise(model, data, status, k_next, controller.output)
            k = k_next
        data.k = k
        return
    t = model.t.tolist()
    rq, rqd, rqdd = list(model.ref_q), list(model.ref_qd), list(model.ref_qdd)
    r = Reference(q=rq[k], qd=rqd[k], qdd=rqdd[k], k=k)
    y = data.y
    ndarray, f64, shape_n = np.ndarray, np.dtype(np.float64), (n,)
    step_ = controller.step
    args = _kernel_args(model, data)
    every_k = max(1, K // 100)
    if every == 1:  # the common case, kept lean: ~1 us of Python a sample
        pending = sorted(c for c in changes if c >= k)
        next_change = pending.pop(0) if pending else -1
        sample = functools.partial(_sample_python, *args)  # binds the shared arguments once
        u = data.u
        while k < k_end:
            if k == next_change:
                _apply_changes(model, data, k)
                sample = functools.partial(_sample_python, *_kernel_args(model, data))
                next_change = pending.pop(0) if pending else -1
            r.q, r.qd, r.qdd, r.k = rq[k], rqd[k], rqdd[k], k
            u = step_(state, t[k], y, r)
            if u.__class__ is not ndarray or u.shape != shape_n or u.dtype != f64:
                u = _as_command(u, n, controller)
            status = sample(u, k)
            if status != OK:
                data.u, data.k = u, k
                _raise(model, data, status, k, controller.output)
            if progress is not None and k % every_k == 0:
                progress(k / K)
            k += 1
        data.u, data.k = u, k
        return
    while k < k_end:
        if k in changes:
            _apply_changes(model, data, k)
            args = _kernel_args(model, data)
        if k % every == 0:
            r.q, r.qd, r.qdd, r.k = rq[k], rqd[k], rqdd[k], k
            u = step_(state, t[k], y, r)
            if u.__class__ is not ndarray or u.shape != shape_n or u.dtype != f64:
                u = _as_command(u, n, controller)
            data.u = u
            stop = k + every if every > 1 else k + 1
        else:
            stop = k + every - k % every
        if stop > k_end:
            stop = k_end
        if every > 1:
            nxt = [c for c in changes if k < c < stop]
            if nxt:
                stop = min(nxt)
        status, k_next = _advance_python(*args, data.u, k, stop)
        if status != OK:
            data.k = k_next
            _raise(model, data, status, k_next, controller.output)
        if progress is not None and k % every_k == 0:
            progress(k / K)
        k = k_next
    data.k = k


def _as_command(u: Any, n: int, controller: Controller) -> np.ndarray:
    """A controller's return value as the float array of n commands the kernel takes."""
    u = np.ascontiguousarray(np.asarray(u, dtype=float).reshape(-1))
    if u.shape != (n,):
        raise ValidationError(
            "controller", f"{type(controller).__name__}.step returned {u.size} values, need {n}"
        )
    return u
