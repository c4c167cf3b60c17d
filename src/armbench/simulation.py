"""The sampled-data closed loop: one simulator for every controller.

Every ``Ts`` seconds the controller reads the *measurement* (sensors: quantization, velocity
estimate, noise, delay) and the reference, and returns its command, which is held
(zero-order hold) while the plant (:mod:`armbench.plant`) is integrated with fixed-step
RK4 sub-steps. A controller slower than the loop (``controller.Ts`` a multiple of ``Ts``)
is called every ``controller.Ts / Ts`` samples and its command held in between.

Data flows one way: :class:`Scenario` (immutable, validated) -> :func:`simulate` ->
:class:`armbench.result.Result`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .controllers.base import Controller, Measurement, Reference, SimContext
from .errors import DivergenceError, ValidationError
from .events import Event, ParameterChange, Payload, PowerFailure, TorquePulse, TorqueStep
from .plant import (
    HAVE_NUMBA,
    LOG_BLOCKS,
    PlantModel,
    PlantOptions,
    loop_step,
    make_workspace,
    pinocchio_step,
    plant_step,
    sense,
)
from .result import Result
from .robot import Robot
from .sensors import Sensors
from .trajectory import Trajectory


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a run.

    robot: the true arm (the plant); controller: the law under test (carries its own
    model); reference: a joint-space Trajectory; duration [s]; Ts: loop period [s]
    (default: the controller's period); plant/sensors options; events; q0, qd0: initial
    state (default: the reference at t = 0); seed for the sensor noise; name.
    """

    robot: Robot
    controller: Controller
    reference: Trajectory
    duration: float
    Ts: float | None = None
    plant: PlantOptions = field(default_factory=PlantOptions)
    sensors: Sensors = field(default_factory=Sensors)
    events: tuple[Event, ...] = ()
    q0: np.ndarray | None = None
    qd0: np.ndarray | None = None
    seed: int = 0
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.robot, Robot):
            raise ValidationError("robot", "must be an armbench Robot (see armbench.robots.load)")
        if not isinstance(self.controller, Controller):
            raise ValidationError("controller", "must be an armbench Controller")
        if not isinstance(self.reference, Trajectory):
            raise ValidationError("reference", "must be an armbench.trajectory.Trajectory")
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
        return int(round(self.duration / self.Ts))


def _plant_mode(controller: Controller, robot: Robot) -> int:
    if controller.output == "voltage":
        return 1
    return 2 if robot.has_motors else 0


def simulate(scenario: Scenario, *, progress: Any = None) -> Result:
    """Run the closed loop and return its :class:`~armbench.result.Result`.

    Raises DivergenceError (time, joint, value) when the state leaves its bounds.
    ``progress(fraction)`` is called about every 1 % of the run when given.
    """
    S = _prepare(scenario)
    _advance(S, S["K"] + 1, progress)
    return _result(S)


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
    base = _prepare(scenario)
    k_b = int(round(at / base["Ts"]))
    if not 0 < k_b <= base["K"]:
        raise ValidationError(
            "at", f"must lie inside the run (0, {scenario.duration:g}] s, got {at!r}"
        )
    preps = {}
    for label, sc in branches.items():
        same = (
            sc.robot is scenario.robot
            and sc.controller is scenario.controller
            and sc.reference is scenario.reference
            and (sc.duration, sc.Ts, sc.plant, sc.sensors, sc.seed)
            == (scenario.duration, scenario.Ts, scenario.plant, scenario.sensors, scenario.seed)
            and _same(sc.q0, scenario.q0)
            and _same(sc.qd0, scenario.qd0)
        )
        if not same:
            raise ValidationError(
                f"branches[{label!r}]",
                "must share robot, controller, reference and options with the scenario "
                "(only the events may differ)",
            )
        ev = _event_arrays(sc, base["t"], base["Ts"], base["every"])
        text, power, changes = ev
        if not (
            np.array_equal(text[:k_b], base["text"][:k_b])
            and np.array_equal(power[:k_b], base["power"][:k_b])
            and {k for k in changes if k < k_b} == {k for k in base["changes"] if k < k_b}
        ):
            raise ValidationError(
                f"branches[{label!r}].events",
                f"must act as the scenario's before the branch time {at:g} s",
            )
        preps[label] = ev
    _advance(base, k_b, None)
    out = {}
    for label, (text, power, changes) in preps.items():
        br = _fork(base, branches[label], text, power, changes)
        _advance(br, br["K"] + 1, None)
        out[label] = _result(br)
    _advance(base, base["K"] + 1, progress)
    return _result(base), out


def _same(a: Any, b: Any) -> bool:
    return (a is None and b is None) or (a is not None and b is not None and np.array_equal(a, b))


def _event_arrays(sc: Scenario, t: np.ndarray, Ts: float, every: int):
    """External torque per sample, power-failure mask, plant changes by sample."""
    n, K = sc.robot.n, t.size - 1
    text = np.zeros((K + 1, n))
    power_off = np.zeros(K + 1, dtype=bool)
    changes: dict[int, list[Event]] = {}
    for ev in sc.events:
        if isinstance(ev, TorqueStep | TorquePulse):
            text[:, ev.joint] += ev.profile(t)
        elif isinstance(ev, PowerFailure):
            k0 = int(round(ev.t / Ts))
            power_off[k0 : k0 + ev.samples * every] = True
        elif isinstance(ev, Payload | ParameterChange):
            changes.setdefault(int(round(ev.t / Ts)), []).append(ev)

    return text, power_off.astype(float), changes


def _prepare(sc: Scenario) -> dict[str, Any]:
    """Everything a run needs, up to and including the first measurement."""
    robot, ctrl = sc.robot, sc.controller
    n, Ts = robot.n, sc.Ts
    K = sc.n_samples
    t = np.arange(K + 1) * Ts
    every = int(round(ctrl.Ts / Ts))
    engine = sc.plant.engine or ("numba" if HAVE_NUMBA else "pinocchio")

    # reference on the loop grid, padded for preview (predictive controllers)
    pad = 256
    t_ref = np.arange(K + 1 + pad) * Ts
    rq, rqd, rqdd = sc.reference.evaluate(t_ref)
    q0 = rq[0].copy() if sc.q0 is None else np.array(sc.q0)
    qd0 = rqd[0].copy() if sc.qd0 is None else np.array(sc.qd0)

    text, power, changes = _event_arrays(sc, t, Ts, every)
    # sensors: configuration and state as flat arrays for the compiled loop
    sens = sc.sensors
    rng = np.random.default_rng(sc.seed)
    res = np.zeros(n)
    if sens.quantize:
        for j, a in enumerate(robot.actuators):
            if a is not None and a.encoder_counts > 0:
                res[j] = 1.0 / a.counts_per_joint_rad
    noise = np.zeros((K + 1, 2 * n))
    if sens.noise_q > 0:
        noise[:, :n] = rng.normal(0.0, sens.noise_q, (K + 1, n))
    if sens.noise_qd > 0:
        noise[:, n:] = rng.normal(0.0, sens.noise_qd, (K + 1, n))
    mode = _plant_mode(ctrl, robot)
    if mode == 1:
        limit = np.array([a.motor.V_max for a in robot.actuators])
    elif mode == 0:
        limit = np.asarray(robot.tau_max, float)
    else:  # torque through the current loop: saturation is seen on the current
        limit = np.full(n, np.inf)
    vmode = {"true": 0, "difference": 1, "filter": 2}[sens.velocity]
    dt_s = Ts * every
    scfg = np.r_[
        vmode,
        dt_s / (dt_s + sens.velocity_tau),
        sens.delay,
        every,
        dt_s,
        float(sens.quantize),
        res,
        limit,
    ]
    sst = np.zeros(3 * n + 2 + (sens.delay + 1) * 2 * n)

    max_speed = (
        np.full(n, sc.plant.max_speed) if sc.plant.max_speed is not None else 50.0 * robot.qd_max
    )
    plant_robot = robot
    pm = PlantModel(plant_robot, mode)
    model_flat = pm.packed(max_speed)
    ws = make_workspace(n)
    inductance = bool(sc.plant.inductance and mode == 1)
    h = Ts / sc.plant.substeps
    substeps = sc.plant.substeps

    x = np.zeros(3 * n)
    x[:n], x[n : 2 * n] = q0, qd0
    LOG = np.zeros((K + 1, len(LOG_BLOCKS) * n))
    LOG[0, :n], LOG[0, n : 2 * n] = q0, qd0
    ctime = np.zeros(K + 1)
    Y = np.zeros((3, n))
    sense(0, x, scfg, sst, noise, Y, LOG)

    ctx = SimContext(
        n=n, Ts=ctrl.Ts, q0=q0.copy(), qd0=qd0.copy(), t=t_ref, ref_q=rq, ref_qd=rqd, ref_qdd=rqdd
    )
    state = ctrl.init_state(ctx)
    # the measurement is a view of the loop's buffer, overwritten every sample
    y = Measurement(q=Y[0], qd=Y[1], qdd=Y[2])
    r = Reference(q=rq[0], qd=rqd[0], qdd=rqdd[0], k=0)
    u = np.zeros(n)
    perf = time.perf_counter
    step_every = max(1, K // 100)
    pin_engine = engine == "pinocchio"
    isfinite = math.isfinite

    return dict(locals())


def _fork(S: dict[str, Any], sc: Scenario, text, power, changes) -> dict[str, Any]:
    """A copy of run S at its current sample that continues as scenario ``sc``."""
    B = dict(S)
    for key in ("x", "sst", "Y", "LOG", "ctime", "u"):
        B[key] = S[key].copy()
    B["state"] = S["ctrl"].copy_state(S["state"])
    B["y"] = Measurement(q=B["Y"][0], qd=B["Y"][1], qdd=B["Y"][2])
    B["r"] = Reference(q=S["r"].q, qd=S["r"].qd, qdd=S["r"].qdd, k=S["r"].k)
    B["sc"], B["text"], B["power"], B["changes"] = sc, text, power, changes
    return B


def _advance(S: dict[str, Any], k_end: int, progress: Any) -> None:
    """Run samples S["k0"] .. k_end - 1 (k_end = K + 1 finishes the run)."""
    K, n, every, t = S["K"], S["n"], S["every"], S["t"]
    ctrl, state, y, r = S["ctrl"], S["state"], S["y"], S["r"]
    rq, rqd, rqdd = S["rq"], S["rqd"], S["rqdd"]
    changes, text, power = S["changes"], S["text"], S["power"]
    plant_robot, pm, model_flat, mode = S["plant_robot"], S["pm"], S["model_flat"], S["mode"]
    max_speed, ws, x, u, LOG = S["max_speed"], S["ws"], S["x"], S["u"], S["LOG"]
    scfg, sst, noise, Y, h = S["scfg"], S["sst"], S["noise"], S["Y"], S["h"]
    substeps, inductance, ctime = S["substeps"], S["inductance"], S["ctime"]
    pin_engine, step_every = S["pin_engine"], S["step_every"]
    perf, isfinite = time.perf_counter, math.isfinite
    k0 = S.get("k0", 0)
    # per-sample Python work is what bounds a 1 kHz loop: look rows up in lists, not arrays
    rows = S.get("rows")
    if rows is None:
        rows = S["rows"] = (list(rq), list(rqd), list(rqdd), t.tolist())
    rq_rows, rqd_rows, rqdd_rows, t_list = rows
    change_set = set(changes)
    ndarray, f64, shape_n = np.ndarray, np.dtype(np.float64), (n,)
    for k in range(k0, k_end):
        if k in change_set:
            for ev in changes[k]:
                plant_robot = ev.apply(plant_robot) if isinstance(ev, Payload) else ev.robot  # type: ignore[union-attr]
            pm = PlantModel(plant_robot, mode)
            model_flat = pm.packed(max_speed)
        if k % every == 0:
            r.q, r.qd, r.qdd, r.k = rq_rows[k], rqd_rows[k], rqdd_rows[k], k
            t0 = perf()
            u = ctrl.step(state, t_list[k], y, r)
            ctime[k] = perf() - t0
            if u.__class__ is not ndarray or u.shape != shape_n or u.dtype != f64:
                u = np.asarray(u, dtype=float).reshape(-1)
                if u.shape != (n,):
                    raise ValidationError(
                        "controller",
                        f"{type(ctrl).__name__}.step returned {u.size} values, need {n}",
                    )
        if k == K:  # log the final sample without integrating past the end
            LOG[k, 6 * n : 7 * n] = 0.0 if power[k] else u
            plant_step(
                model_flat,
                inductance,
                h,
                0,
                x.copy(),
                LOG[k, 6 * n : 7 * n],
                text[k],
                LOG[k, 2 * n : 6 * n],
                ws,
            )
            break
        if pin_engine:
            bad = _loop_step_pinocchio(
                k,
                plant_robot,
                pm,
                x,
                u,
                LOG,
                text,
                power,
                scfg,
                sst,
                noise,
                Y,
                h,
                substeps,
                inductance,
                max_speed,
            )
        else:
            bad = loop_step(
                k,
                model_flat,
                ws,
                x,
                u,
                LOG,
                text,
                power,
                scfg,
                sst,
                noise,
                Y,
                h,
                substeps,
                inductance,
            )
        if bad <= -2:
            j = -2 - bad
            raise DivergenceError(float(t[k]), j, f"{ctrl.output} command", float(u[j]))
        if bad >= 0:
            pos_ok = isfinite(x[bad])
            val = x[n + bad] if pos_ok else x[bad]
            raise DivergenceError(
                float(t[k + 1]),
                bad,
                "speed" if pos_ok else "position",
                float(val),
                float(max_speed[bad]),
            )
        if progress is not None and k % step_every == 0:
            progress(k / K)

    S["k0"] = k_end
    S["plant_robot"], S["pm"], S["model_flat"], S["u"] = plant_robot, pm, model_flat, u


def _result(S: dict[str, Any]) -> Result:
    K, n, every, LOG, mode, robot = S["K"], S["n"], S["every"], S["LOG"], S["mode"], S["robot"]
    rq, rqd, rqdd, t, text = S["rq"], S["rqd"], S["rqdd"], S["t"], S["text"]
    sc, ctrl, state, engine = S["sc"], S["ctrl"], S["state"], S["engine"]
    blk = {name: LOG[:, i * n : (i + 1) * n].copy() for i, name in enumerate(LOG_BLOCKS)}
    cur = blk["current"]
    sat_cmd = blk["saturated"] > 0.5
    sat_cur = np.zeros_like(sat_cmd)
    if mode in (1, 2):
        imax = np.array([a.motor.I_max for a in robot.actuators])
        sat_cur = np.abs(cur) >= imax * (1 - 1e-12)
        if mode == 2:  # the current loop can also run out of supply voltage (i < I_max)
            vmax = np.array([a.motor.V_max for a in robot.actuators])
            sat_cur |= np.abs(blk["voltage"]) >= vmax * (1 - 1e-12)
    rq_, rqd_, rqdd_ = rq[: K + 1], rqd[: K + 1], rqdd[: K + 1]
    return Result(
        scenario=sc,
        t=t,
        q=blk["q"],
        qd=blk["qd"],
        qdd=blk["qdd"],
        q_ref=rq_.copy(),
        qd_ref=rqd_.copy(),
        qdd_ref=rqdd_.copy(),
        q_meas=blk["q_meas"],
        command=blk["command"],
        tau=blk["tau"],
        voltage=blk["voltage"],
        current=cur,
        disturbance=text,
        saturated=sat_cmd | sat_cur,
        controller_samples=(np.arange(K + 1) % every == 0),
        controller_stats=ctrl.stats(state),
        engine=engine,
    )


def _loop_step_pinocchio(
    k, robot, pm, x, u, LOG, text, power, scfg, sst, noise, Y, h, substeps, inductance, max_speed
) -> int:
    """loop_step with pinocchio.aba as the forward dynamics (engine "pinocchio")."""
    n = robot.n
    if not np.all(np.isfinite(u)):
        return -2 - int(np.argmax(~np.isfinite(u)))
    lim = scfg[6 + n : 6 + 2 * n]
    cmd = LOG[k, 6 * n : 7 * n]
    cmd[:] = 0.0 if power[k] else u
    LOG[k, 8 * n : 9 * n] = np.abs(cmd) > lim
    bad = pinocchio_step(
        robot, pm, inductance, h, substeps, x, cmd, text[k], LOG[k, 2 * n : 6 * n], max_speed
    )
    if bad >= 0:
        return bad
    LOG[k + 1, :n], LOG[k + 1, n : 2 * n] = x[:n], x[n : 2 * n]
    sense(k + 1, x, scfg, sst, noise, Y, LOG)
    return -1
