"""The SCORBOT study: four controllers on a SCORBOT-ER V plus like the real arm, as in the paper.

Source: the paper "Trajectory Tracking and Disturbance Rejection Performance Analysis of Classical
and Advanced Controllers for a SCORBOT Robot" ("the paper"); the set-up,
the tuning and the results are in ``docs/scorbot-study.md``.

* **Plants**: the realistic SCORBOT (:mod:`armbench.model.robots.scorbot`): two-inertia joints
  with gear backlash and belt compliance between the motor-side encoder and the link,
  Coulomb and static friction with a Stribeck curve, one sample of computation delay,
  the 19.1 V amplifier limit; every plant is drawn from the uncertainty family
  (:func:`armbench.model.robots.scorbot.draw_plant`): tuning plants from seed ``TRAIN_SEED``,
  held-out plants from seed ``HELDOUT_SEED``, never the same. ``plant="ideal"`` is the
  rigid Table 1 arm, the controllers' own model (the earlier study).
* **Sensing**: the arm's own, motor encoders only (96 counts per motor turn); each
  controller declares its velocity estimator (the encoder difference through a
  first-order low-pass of time constant ``tau_v``, tuned with its gains).
  ``sensing="ideal"`` gives the exact angle and an ideal tachometer instead.
* **Controllers** (all command voltage within +-19.1 V, all carry the *nominal* rigid arm
  as their model where they have one):

  - PID: the discrete velocity-form PID with anti-windup of Eq. (11), Table 5's Kp, Ti,
    Td scaled by the tuned factors, KT as printed;
  - Fuzzy: the model-free Mamdani controllers of Table 4 (inputs e, e', e''; the rule
    base designed in docs/fuzzy-scorbot.md), in the incremental form (rule output is
    the voltage's rate, so the controller can hold gravity without a model term), the
    Table 4 universes scaled by the tuned input gains; no feed-forward of any kind.
    ``Fuzzy+G`` is its own row (``controllers=ROWS``): the fuzzy controller plus the
    gravity and friction feed-forward of the nominal model, tuned as its own controller
    (not the paper's design);
  - MPC+G: per-joint predictive control, Eqs. (9)-(10), Table 3 horizons, with gravity
    compensation through an inverse model of motor and belt *identified* by least
    squares from an excitation run of the nominal realistic arm
    (:func:`identify_inverse_model`), not copied from the plant's parameters;
  - Computed torque: Eq. (6) with a PID outer loop on the nominal model, its torque
    turned into voltage through the nominal inverse actuator model.
* **Path**: :mod:`armbench.studies.scorbot_path` (24 s, base fastest at 10-14 s and near
  its voltage limit); a 2 N m torque step on the elbow at 13 s. Each run first holds the
  path's start for ``HOLD`` = 1 s under its controller (the arm holding its posture
  before the test), not counted in any metric.
* **Fair tuning** (:func:`retune_gains`): every controller gets the same number of trials of
  Optuna's seeded TPE over its own space (:data:`SPACES`) and the same objective
  (:func:`objective`: tracking error relative to the paper's best, voltage chatter, time
  at the voltage limit) on the same training plants; the chosen gains, with the search
  that found them, are shipped in ``scorbot_gains.json`` and reused by default.
* **Statistics**: every controller runs on the same held-out plants (``plants``, default
  30); Tables 6 and 7 give the median [5th, 95th percentile] beside the paper's values,
  and the paired comparison (:func:`armbench.batch.paired`) ranks the controllers per
  joint with a bootstrap interval and a Wilcoxon test.

Metrics per run (docs/metrics.md): RMS of the true error (link angle) and of the measured
one (what the encoder shows), RSD, IA (reported, not used to rank), the disturbance's
peak effect and its compensation time (band relative to that peak,
:func:`armbench.analysis.metrics.disturbance_response`, on the difference between the disturbed
run and the same run branched at 13 s without the step), the voltage's total variation
per second and the share of samples at the voltage limit (counted at the clamp).
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from armbench.analysis import metrics as M
from armbench.control.base import Controller
from armbench.model.robot import Robot
from armbench.sim.events import TorqueStep
from armbench.sim.plant import PlantOptions
from armbench.sim.result import Result
from armbench.sim.sensors import Sensors
from armbench.sim.simulate import Scenario, simulate_branches
from armbench.studies import scorbot_paper
from armbench.studies.base import StudyResult, worker_pool
from armbench.studies.scorbot_path import joint_reference
from armbench.util.errors import ArmbenchError, ValidationError

NAME = "scorbot"
TITLE = "SCORBOT-ER V plus: PID, fuzzy, MPC+G and computed torque under a 2 N m elbow step"
CONTROLLERS = ("PID", "Fuzzy", "MPC+G", "Computed torque")
# the rows a study may run: the four, and the fuzzy controller with the model's gravity and
# friction feed-forward as its own row (tuned as its own controller; not run by default)
ROWS = ("PID", "Fuzzy", "Fuzzy+G", "MPC+G", "Computed torque")
TUNED = ROWS
JOINTS = ("Base", "Shoulder", "Elbow")
T_DIST, JOINT_DIST, TAU_DIST = 13.0, 2, 2.0  # on the path's clock
# the noise floor's step: a millionth of TAU_DIST, so its branch shows what the loop does by
# itself (limit cycles, counts) and a cell is reported only where the 2 N m effect stands out
TAU_FLOOR = 2e-6
FLOOR_FACTOR, FLOOR_COUNTS = 3.0, 3.0  # measurable: peak > 3x the floor's and >= 3 counts
# an oscillation is content above 1.5x the path's band (99.9 % of the reference's power)
OSC_EDGE = 1.5
OSC_FLAG = 0.5  # named in the notes where it holds half the error RMS or more
DURATION = 24.0
SHORT = (3.0, 1.5)  # the test variant: duration, step time [s] (path's clock)
# every run starts with the arm holding the path's first posture for HOLD seconds under
# its controller (as a real arm does before a test), so that no controller is judged by
# how it picks up the arm's weight from a zero command; metrics and events use the
# path's clock, which starts at HOLD
HOLD = 1.0
TRAIN_SEED, HELDOUT_SEED = 1101, 2202
GAINS_FILE = Path(__file__).with_name("scorbot_gains.json")
TRIALS = 40  # tuning trials per controller: the shipped gains' record (scorbot_gains.json)
REL_BAND = 0.1  # compensation band: 10 % of the disturbance's own peak (docs/metrics.md)

# the paper's Table 6 (RMS, RSD, IA per joint) and Table 7 (compensation time [s])
PAPER_TABLE6 = {
    "PID": [(0.0316, 0.0357, 0.9997), (0.0168, 0.0393, 0.9996), (0.0204, 0.0169, 0.9933)],
    "Fuzzy": [(0.0243, 0.0280, 0.9997), (0.0045, 0.0107, 0.9999), (0.0031, 0.0025, 0.9991)],
    "MPC+G": [(0.0010, 0.0115, 0.9998), (0.0019, 0.0046, 1.0000), (0.0063, 0.0052, 0.9999)],
    "Computed torque": [
        (0.0402, 0.0475, 0.9992),
        (0.0051, 0.0115, 0.9999),
        (0.0044, 0.0036, 0.9977),
    ],
}
# the base MPC+G cell (RMS 0.0010 with RSD 0.0115) implies a reference RMS of 0.087 rad,
# ten times below every other cell's 0.8-0.9: read as a misprint of 0.0100
PAPER_BASE_MPC_CORRECTED = 0.0100
PAPER_TABLE7 = {
    "PID": (1.15, 0.99, 1.02),
    "Fuzzy": (1.28, 0.35, 0.44),
    "MPC+G": (0.45, 0.14, 0.42),
    "Computed torque": (1.7, 0.47, 0.46),
}
PAPER_BEST_RMS = (PAPER_BASE_MPC_CORRECTED, 0.0019, 0.0031)  # per joint, misprint read
PAPER_BEST_COMP = (0.45, 0.14, 0.42)

# the tuning objective's scales (objective())
TV_SCALE = 1000.0  # [V/s] of voltage total variation that costs as much as the paper's RMS
LIMIT_SCALE = 0.1  # share of samples at the limit that costs as much

# the tuning spaces: name -> (low, high), searched log-uniformly
SPACES: dict[str, dict[str, tuple[float, float]]] = {
    # factors on Table 5's Kp, Ti, Td; velocity filter time constant [s]
    "PID": {"kp": (0.25, 16.0), "ti": (0.1, 10.0), "td": (0.02, 2.0), "tau_v": (5e-4, 0.03)},
    # factors on Table 4's error, rate and acceleration universes (as input gains), the
    # incremental output gain [1/s]
    "Fuzzy": {
        "ge": (0.3, 30.0),
        "gr": (0.1, 30.0),
        "ga": (0.01, 3.0),
        "gu": (5.0, 2000.0),
        "tau_v": (5e-4, 0.03),
    },
    # Eq. (10) weights, the disturbance estimate's gain
    "MPC+G": {
        "delta": (1e4, 1e8),
        "lam": (0.05, 20.0),
        "dist_gain": (0.002, 0.5),
        "tau_v": (5e-4, 0.03),
    },
    # outer-loop natural frequency [rad/s], Ki = ki Kp Kv
    "Computed torque": {"wn": (5.0, 200.0), "ki": (0.005, 0.5), "tau_v": (5e-4, 0.03)},
}
# the paper's values as printed (Tables 2-5), with the arm's own sensing (differences)
PUBLISHED: dict[str, dict[str, float]] = {
    "PID": {"kp": 1.0, "ti": 1.0, "td": 1.0, "tau_v": 0.0},
    "Fuzzy": {"ge": 1.0, "gr": 1.0, "ga": 1.0, "gu": 100.0, "tau_v": 0.0},
    "MPC+G": {"delta": 1e6, "lam": 1.0, "dist_gain": 0.05, "tau_v": 0.0},
    "Computed torque": {"wn": 0.0, "ki": 0.0, "tau_v": 0.0},  # Table 2's Kp, Kv
}


# ------------------------------------------------------------------ plants and models


@lru_cache(maxsize=1)
def nominal_model() -> Robot:
    """The controllers' model: the rigid Table 1 arm with the motors' data sheet values
    (immutable, so one shared instance)."""
    from armbench.model.robots import load

    return load("scorbot-er-v-plus")


def plant_sample(split: str, i: int, kind: str = "realistic") -> tuple[Robot, PlantOptions]:
    """Plant ``i`` of ``split`` ("train", "heldout" or "nominal"); ``kind="ideal"``: the
    rigid nominal arm (every index the same plant)."""
    from armbench.model.robots import scorbot as sb

    if kind == "ideal":
        return nominal_model(), PlantOptions()
    if kind != "realistic":
        raise ValidationError("plant", f"must be 'realistic' or 'ideal', got {kind!r}")
    if split == "nominal":
        robot, settings = sb.realistic_nominal()
        return robot, PlantOptions(**settings)
    seeds = {"train": TRAIN_SEED, "heldout": HELDOUT_SEED}
    if split not in seeds:
        raise ValidationError("split", f"must be 'train', 'heldout' or 'nominal', got {split!r}")
    robot, settings, _ = sb.draw_plant(seeds[split], i)
    return robot, PlantOptions(**settings)


@lru_cache(maxsize=1)
def held_reference() -> Any:
    """The path preceded by ``HOLD`` seconds at its first posture (study clock = path
    clock + HOLD)."""
    from armbench.motion.trajectory import Sampled

    dt = 0.01
    t = np.arange(0.0, DURATION + 1e-9, dt)
    q = joint_reference().evaluate(t)[0]
    hold = np.arange(0.0, HOLD - 1e-9, dt)
    return Sampled(
        np.concatenate([hold, t + HOLD]),
        np.vstack([np.repeat(q[:1], hold.size, axis=0), q]),
        bc_type="clamped",
    )


def sensors_for(params: Mapping[str, float], sensing: str = "arm") -> Sensors:
    """The sensing of a controller: the arm's encoders with the controller's velocity
    estimator (a low-pass of time constant ``tau_v`` on the encoder difference; 0: the
    plain difference), or ``sensing="ideal"`` (exact angle, ideal tachometer)."""
    if sensing == "ideal":
        return Sensors.ideal()
    if sensing != "arm":
        raise ValidationError("sensing", f"must be 'arm' or 'ideal', got {sensing!r}")
    tau = float(params.get("tau_v", 0.0))
    if tau > 0:
        return Sensors(quantize=True, velocity="filter", velocity_tau=tau)
    return Sensors.encoders()


# ------------------------------------------------------------------ the inverse model


@lru_cache(maxsize=1)
def excitation_reference() -> Any:
    """A 20 s excitation for identification: per joint a sum of three sines (0.13-1.1 Hz)
    about a mid-workspace posture, reaching 2.6 / 0.9 / 1.2 rad/s (the path's speeds and
    more) and the shoulder's and elbow's gravity range."""
    from armbench.motion.trajectory import Sampled

    t = np.arange(0.0, 20.0 + 1e-9, 0.01)
    f = np.array([[0.13, 0.41, 0.93], [0.17, 0.53, 1.1], [0.11, 0.47, 0.97]])
    A = np.array([[1.0, 0.4, 0.15], [0.5, 0.15, 0.05], [0.5, 0.2, 0.08]])
    c = np.array([0.6, 0.45, 1.2])
    ramp = np.clip(t / 1.0, 0, 1) ** 2  # start at rest
    q = c + ramp[:, None] * np.stack(
        [sum(A[j, i] * np.sin(2 * np.pi * f[j, i] * t) for i in range(3)) for j in range(3)], 1
    )
    return Sampled(t, q, bc_type="clamped")


def identify(kind: str = "realistic") -> Any:
    """Identify the inverse motor-and-belt model the MPC+G uses: an excitation run of the
    nominal arm (``kind``) under the paper's PID (Table 5, velocity from the filtered
    encoder difference), its recorded voltages and encoder readings fitted by
    :func:`armbench.control.mpc.identify_inverse_model` against the nominal model."""
    from armbench.control.mpc import identify_inverse_model
    from armbench.sim.simulate import simulate

    robot, opts = plant_sample("nominal", 0, kind)
    model = nominal_model()
    sc = Scenario(
        robot=robot,
        controller=scorbot_paper.pid_table5(model=model, scale=2.0, derivative_source="measured"),
        reference=excitation_reference(),
        duration=20.0,
        plant=opts,
        sensors=Sensors(quantize=True, velocity="filter", velocity_tau=0.005),
        name="scorbot excitation",
    )
    res = simulate(sc)
    return identify_inverse_model(res.t, res.voltage, res.q_meas, model)


def inverse_model_from(data: Mapping[str, Any] | None) -> Any:
    from armbench.control.mpc import InverseActuatorModel

    if not data:
        return None
    return InverseActuatorModel.from_dict(data)


# ------------------------------------------------------------------ controllers


def controller(
    label: str, params: Mapping[str, float], model: Robot, inverse_model: Any = None
) -> Controller:
    """The study's controller ``label`` (one of ROWS) designed from ``params`` (a point of
    its space in :data:`SPACES`; :data:`PUBLISHED` for the paper's values)."""
    from armbench.control.computed_torque import ComputedTorque
    from armbench.control.fuzzy.controller import FuzzyController
    from armbench.control.pid import PID
    from armbench.control.voltage_drive import VoltageDrive

    p = dict(params)
    if label == "PID":
        return PID.from_time_constants(
            Kp=np.array([140.0, 110.0, 80.0]) * p["kp"],
            Ti=np.array([0.17, 0.2, 0.2]) * p["ti"],
            Td=np.array([0.22, 0.182, 0.2]) * p["td"],
            KT=[2.018, 1.401, 2.062],
            form="velocity",
            output_kind="voltage",
            u_min=-19.1,
            u_max=19.1,
            Ts=1e-3,
            model=model,
            derivative_source="measured",
        )
    if label in ("Fuzzy", "Fuzzy+G"):
        return FuzzyController(
            form="incremental",
            output_gain=p["gu"],
            input_gain=(p["ge"], p["gr"], p["ga"]),
            gravity_compensation=label == "Fuzzy+G",
            model=model,
        )
    if label == "MPC+G":
        return scorbot_paper.mpc_table3(
            model,
            delta=p["delta"],
            lam=p["lam"],
            dist_gain=p["dist_gain"],
            inverse_model=inverse_model,
        )
    if label == "Computed torque":
        if p["wn"] <= 0:  # the paper's Table 2
            return VoltageDrive(scorbot_paper.computed_torque_table2(model), model)
        Kp, Kv = p["wn"] ** 2, 2 * p["wn"]
        return VoltageDrive(
            ComputedTorque(model=model, Kp=[Kp] * 3, Kd=[Kv] * 3, Ki=[p["ki"] * Kp * Kv] * 3),
            model,
        )
    raise ValidationError("controller", f"unknown study controller {label!r}; known: {ROWS}")


def _space_of(label: str) -> str:
    return "Fuzzy" if label == "Fuzzy+G" else label


def scenario(
    label: str,
    params: Mapping[str, float] | None = None,
    *,
    split: str = "nominal",
    index: int = 0,
    plant: str = "realistic",
    sensing: str = "arm",
    short: bool = False,
    disturbance: bool = True,
    inverse_model: Any = None,
) -> Scenario:
    """The scenario of one controller on one plant (``split``/``index``); ``params``
    default to the shipped tuned gains."""
    if params is None:
        params = tuned_params(label)
        if label == "MPC+G" and inverse_model is None:
            inverse_model = inverse_model_from(load_gains().get("inverse_model"))
    robot, opts = plant_sample(split, index, plant)
    model = nominal_model()
    duration, t_d = SHORT if short else (DURATION, T_DIST)
    events = (TorqueStep(t=HOLD + t_d, joint=JOINT_DIST, torque=TAU_DIST),) if disturbance else ()
    return Scenario(
        robot=robot,
        controller=controller(label, params, model, inverse_model),
        reference=held_reference(),
        duration=HOLD + duration,
        events=events,
        plant=opts,
        sensors=sensors_for(params, sensing),
        name=f"scorbot {label} ({plant} plant {split}/{index})",
    )


# ------------------------------------------------------------------ one run, its metrics


def run_metrics(
    dist: Result, undist: Result, t_d: float, floor: Result | None = None
) -> dict[str, np.ndarray]:
    """The study's per-joint metrics of one plant (module doc) over the path (t >= HOLD;
    ``t_d`` the step time on the path's clock; ``floor`` the branch with the negligible
    step, without which the compensation time is not measurable anywhere)."""
    w = dist.t >= HOLD - 1e-9
    t = dist.t[w] - HOLD
    e, em = dist.e[w], (dist.q_ref - dist.q_meas)[w]
    counts = encoder_counts(nominal_model())  # the plants' encoders are the data sheet's
    fl = floor if floor is not None else dist  # the run against itself: a floor = its effect

    def effect(err: Any, base: Any, fl_err: Any) -> M.DisturbanceEffect:
        return M.disturbance_effect(
            t, err - base, t_d, floor=fl_err - base, resolution=counts,
            factor=FLOOR_FACTOR, counts=FLOOR_COUNTS, rel_band=REL_BAND,
            final_window=min(1.0, 0.25 * (t[-1] - t_d)),  # the final level: the last 1 s
        )  # fmt: skip

    true = effect(e, undist.e[w], fl.e[w])
    # the same as the encoders see it (the paper could measure only that)
    meas = effect(em, (undist.q_ref - undist.q_meas)[w], (fl.q_ref - fl.q_meas)[w])
    comp, peak, comp_m, peak_m = true.time, true.peak, meas.time, meas.peak
    # limit cycles: what the loop does above the path's own band, on the run without the
    # step (its transient is not a cycle); the same edge for the error and the voltage
    quiet = undist if floor is not None else dist
    edge = OSC_EDGE * M.path_band(t, quiet.q_ref[w])
    osc_e = M.oscillation(t, quiet.e[w], edge)
    osc_v = M.oscillation(t, quiet.voltage[w], edge)
    vmax = 19.1
    V = dist.voltage[w]
    return {
        "rms": np.sqrt(np.mean(e**2, axis=0)),
        "rms_meas": np.sqrt(np.mean(em**2, axis=0)),
        "rsd": np.asarray(M.rsd(dist.q_ref[w], dist.q[w]), float),
        "ia": np.asarray(M.ia(dist.q_ref[w], dist.q[w]), float),
        "comp": comp,
        "peak": peak,
        "comp_meas": comp_m,
        "peak_meas": peak_m,
        "floor": true.floor,
        "measurable": true.measurable.astype(float),
        "measurable_meas": meas.measurable.astype(float),
        "offset": true.offset,
        "osc_f": osc_e.frequency,
        "osc_share": osc_e.share,
        "osc_v_f": osc_v.frequency,
        "osc_v_share": osc_v.share,
        "tv": np.asarray(M.total_variation_rate(t, V), float),
        "at_limit": np.asarray(M.at_limit_fraction(V, vmax), float),
    }


METRIC_KEYS = (
    "rms", "rms_meas", "rsd", "ia", "comp", "peak", "comp_meas", "peak_meas", "floor",
    "measurable", "measurable_meas", "offset", "osc_f", "osc_share", "osc_v_f", "osc_v_share",
    "tv", "at_limit",
)  # fmt: skip


def objective(m: Mapping[str, np.ndarray]) -> float:
    """The tuning objective of one run, the same for every controller: per joint the
    true RMS over the paper's best RMS, plus the voltage's total variation over
    ``TV_SCALE`` (chatter), plus the share of samples at the limit over ``LIMIT_SCALE``,
    summed over the joints (each term 1 at: the paper's best error, 1000 V/s of
    chatter, 10 % of the time at the clamp)."""
    return float(
        np.sum(np.asarray(m["rms"]) / np.asarray(PAPER_BEST_RMS))
        + np.sum(np.asarray(m["tv"])) / TV_SCALE
        + np.sum(np.asarray(m["at_limit"])) / LIMIT_SCALE
    )


FAILED_OBJECTIVE = 1e3  # a diverged run's objective


def _one(job: tuple) -> dict[str, Any]:
    """Run one (controller, plant) job; returns plain data (a light pipe)."""
    label, params, inv, split, i, plant, sensing, short, branch, keep = job
    from armbench.util.errors import DivergenceError

    inverse = inverse_model_from(inv) if label == "MPC+G" else None
    base = scenario(label, params, split=split, index=i, plant=plant, sensing=sensing,
                    short=short, disturbance=False, inverse_model=inverse)  # fmt: skip
    t_d = SHORT[1] if short else T_DIST
    dist = scenario(label, params, split=split, index=i, plant=plant, sensing=sensing,
                    short=short, inverse_model=inverse).replace(
        robot=base.robot, controller=base.controller, reference=base.reference
    )  # fmt: skip
    out: dict[str, Any] = {"label": label, "split": split, "index": i}
    try:
        if branch:
            floor = dist.replace(
                events=(TorqueStep(t=HOLD + t_d, joint=JOINT_DIST, torque=TAU_FLOOR),)
            )
            undist, br = simulate_branches(base, {"d": dist, "floor": floor}, at=HOLD + t_d)
            res = br["d"]
            m = run_metrics(res, undist, t_d, br["floor"])
        else:
            from armbench.sim.simulate import simulate

            res = simulate(dist)
            m = run_metrics(res, res, t_d)  # no branch: comp/peak meaningless (tuning)
        out.update(status="ok", metrics={k: np.asarray(v).tolist() for k, v in m.items()})
        if keep:
            out["result"] = res
    except DivergenceError as exc:
        out.update(status="diverged", message=str(exc))
    return out


def _pool_map(fn: Callable[[Any], Any], jobs: list, workers: int) -> list:
    if workers > 1 and len(jobs) > 1 and "fork" in mp.get_all_start_methods():
        with worker_pool(workers) as pool:  # Ctrl-C: one line, workers ended
            return pool.map(fn, jobs, chunksize=1)
    return [fn(j) for j in jobs]


def _warm(labels: Sequence[str] = (), plant: str = "realistic", sensing: str = "arm") -> None:
    """What every worker would otherwise build again, done once before the workers fork:
    the path, the fuzzy surfaces, and each controller's compiled loop (a 5 ms run; two
    workers compiling the same kernel at once race on numba's cache)."""
    from armbench.sim.simulate import simulate

    held_reference()
    scorbot_paper.fuzzy_table4().surfaces()
    for label in labels:
        p = {k: math.sqrt(lo * hi) for k, (lo, hi) in SPACES[_space_of(label)].items()}
        inv = identify_cached() if label == "MPC+G" else None
        sc = scenario(label, p, plant=plant, sensing=sensing, inverse_model=inv)
        simulate(sc.replace(duration=0.005, events=()))


@lru_cache(maxsize=1)
def identify_cached() -> Any:
    """The shipped identified model if there is one, else a fresh identification."""
    if GAINS_FILE.exists():
        return inverse_model_from(load_gains().get("inverse_model"))
    return identify()


def evaluate(
    label: str,
    params: Mapping[str, float],
    split: str,
    indices: Sequence[int],
    *,
    inverse_model: Mapping[str, Any] | None = None,
    plant: str = "realistic",
    sensing: str = "arm",
    short: bool = False,
    branch: bool = True,
    workers: int = 1,
    keep_first: bool = False,
) -> list[dict[str, Any]]:
    """Run ``label`` with ``params`` on plants ``indices`` of ``split``: one row per plant
    (status, per-joint metrics). The one place the study runs batches: a batch engine
    (:mod:`armbench.batch`) could stand in here."""
    jobs = [
        (label, dict(params), inverse_model, split, i, plant, sensing, short, branch,
         keep_first and k == 0)
        for k, i in enumerate(indices)
    ]  # fmt: skip
    return _pool_map(_one, jobs, workers)


# ------------------------------------------------------------------ fair tuning


def tune(
    label: str,
    *,
    trials: int = TRIALS,
    train: int = 3,
    seed: int = 0,
    inverse_model: Mapping[str, Any] | None = None,
    workers: int = 1,
    short: bool = False,
) -> dict[str, Any]:
    """Tune ``label`` over its space with Optuna's TPE (seeded: the same ``seed`` gives the
    same trials), ``trials`` evaluations of :func:`objective` averaged over ``train``
    training plants (disturbed run, no branch). The first trial is the space's geometric
    centre. Returns the best params and the history."""
    import optuna

    space = SPACES[_space_of(label)]
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(8, trials))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    study.enqueue_trial({k: math.sqrt(lo * hi) for k, (lo, hi) in space.items()})
    history = []

    def f(trial: Any) -> float:
        p = {k: trial.suggest_float(k, lo, hi, log=True) for k, (lo, hi) in space.items()}
        rows = evaluate(label, p, "train", range(train), inverse_model=inverse_model,
                        branch=False, workers=workers, short=short)  # fmt: skip
        vals = [objective(r["metrics"]) if r["status"] == "ok" else FAILED_OBJECTIVE
                for r in rows]  # fmt: skip
        v = float(np.mean(vals))
        history.append({"trial": trial.number, "params": p, "objective": v})
        return v

    study.optimize(f, n_trials=trials)
    return {
        "params": dict(study.best_params),
        "objective": float(study.best_value),
        "history": history,
    }


def retune_gains(
    *,
    trials: int = TRIALS,
    train: int = 3,
    seed: int = 0,
    workers: int | None = None,
    path: Path | None = None,
    labels: Sequence[str] = TUNED,
) -> dict[str, Any]:
    """Redo the fair tuning (every controller the same ``trials`` on the same ``train``
    plants, the same objective), identify the MPC's inverse model first, and write the
    result to ``scorbot_gains.json`` (or ``path``)."""
    workers = workers or min(2, os.cpu_count() or 1)
    _warm(labels)
    t0 = time.perf_counter()
    inv = identify()
    doc: dict[str, Any] = {
        "how": (
            f"armbench.studies.scorbot.retune_gains(trials={trials}, train={train}, seed={seed}): "
            f"Optuna TPE (seed {seed}), {trials} trials per controller, objective "
            "scorbot.objective averaged over training plants 0..{train - 1} of seed "
            f"{TRAIN_SEED} (realistic plant, arm's sensing, the 24 s path with the step)"
        ).replace("{train - 1}", str(train - 1)),
        "objective": "sum_j rms_j / paper_best_j + sum_j TV_j / 1000 V/s + sum_j at_limit_j / 0.1",
        "spaces": {k: {n: list(r) for n, r in v.items()} for k, v in SPACES.items()},
        "inverse_model": inv.to_dict(),
        "inverse_model_how": "identify(): 20 s excitation of the nominal realistic arm under "
        "Table 5's PID (Kp x2), least squares on voltage and encoder readings",
        "controllers": {},
    }
    for label in labels:
        res = tune(label, trials=trials, train=train, seed=seed,
                   inverse_model=inv.to_dict(), workers=workers)  # fmt: skip
        doc["controllers"][label] = res
    doc["seconds"] = round(time.perf_counter() - t0, 1)
    target = path or GAINS_FILE
    target.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    load_gains.cache_clear()
    return doc


@lru_cache(maxsize=1)
def load_gains() -> dict[str, Any]:
    """The shipped tuned gains (``scorbot_gains.json``)."""
    if not GAINS_FILE.exists():
        raise ArmbenchError(
            f"{GAINS_FILE.name} is missing: run `armbench study scorbot -O retune=true`"
        )
    return json.loads(GAINS_FILE.read_text())


def tuned_params(label: str) -> dict[str, float]:
    ctrls = load_gains()["controllers"]
    return dict(ctrls[label if label in ctrls else _space_of(label)]["params"])


# ------------------------------------------------------------------ the study


def run(
    *,
    short: bool = False,
    plants: int | None = None,
    gains: str = "tuned",
    plant: str = "realistic",
    sensing: str = "arm",
    controllers: Sequence[str] = CONTROLLERS,
    retune: bool = False,
    trials: int = TRIALS,
    train: int = 3,
    workers: int | None = None,
) -> StudyResult:
    """Run the study on ``plants`` held-out plants (default 30; 3 for the ``short``
    variant); ``retune`` redoes the fair tuning first (minutes), ``gains="published"``
    uses the paper's tables instead; ``controllers=ROWS`` adds the Fuzzy+G row."""
    if plants is None:
        plants = 3 if short else 30
    for c in controllers:
        if c not in ROWS:
            raise ValidationError("controllers", f"unknown {c!r}; known: {', '.join(ROWS)}")
    if gains not in ("tuned", "published"):
        raise ValidationError("gains", f"must be 'tuned' or 'published', got {gains!r}")
    if not (isinstance(plants, int) and plants >= 1):
        raise ValidationError("plants", f"must be an integer >= 1, got {plants!r}")
    workers = workers or min(2, os.cpu_count() or 1)
    if retune:
        retune_gains(trials=trials, train=train, workers=workers)
    _warm(controllers, plant, sensing)
    t0 = time.perf_counter()
    g = load_gains() if gains == "tuned" or "MPC+G" in controllers else {}
    inv = g.get("inverse_model")
    jobs = []
    for label in controllers:
        params = tuned_params(label) if gains == "tuned" else PUBLISHED[_space_of(label)]
        for k in range(plants):
            jobs.append((label, dict(params), inv if label == "MPC+G" else None, "heldout",
                         k, plant, sensing, short, True, k == 0))  # fmt: skip
    # the predictive controller is the slowest: its jobs first so the workers finish together
    jobs.sort(key=lambda j: j[0] != "MPC+G")
    rows = _pool_map(_one, jobs, workers)
    wall = time.perf_counter() - t0
    by: dict[str, list[dict[str, Any]]] = {c: [] for c in controllers}
    results: dict[str, Result] = {}
    for r in sorted(rows, key=lambda r: r["index"]):
        by[r["label"]].append(r)
        if "result" in r:
            results[r["label"]] = r["result"]
    stats = _statistics(by)
    tables = _tables(stats, by, gains, plant, sensing, plants)
    return StudyResult(
        name=NAME,
        title=TITLE
        + f" - {plant} plant, {'encoders' if sensing == 'arm' else 'ideal sensing'}, "
        + f"{plants} held-out plants"
        + (" (short variant)" if short else "")
        + ("" if gains == "tuned" else " - published gains"),
        results={k: results[k] for k in controllers if k in results},
        tables=tables,
        notes=_notes(stats, short),
        options={
            "plants": plants,
            "gains": gains,
            "plant": plant,
            "sensing": sensing,
            "short": short,
        },  # fmt: skip
        # Table 7 is the study's (against the noise floor): not the one-run definition again
        extra={"rows": by, "stats": stats, "wall_s": wall, "own_metrics": ("compensation_time",)},
    )


# ------------------------------------------------------------------ statistics and tables


def _column(rows: list[dict[str, Any]], key: str) -> np.ndarray:
    """(plants, joints) of metric ``key`` over the ok rows (diverged rows: NaN)."""
    out = np.full((len(rows), 3), np.nan)
    for i, r in enumerate(rows):
        if r["status"] == "ok":
            out[i] = r["metrics"][key]
    return out


def _summary(x: np.ndarray) -> dict[str, np.ndarray]:
    """Median and 5th/95th percentiles per joint (inf counts as the largest value)."""
    y = np.where(np.isnan(x), np.inf, x)
    return {
        "median": np.percentile(y, 50, axis=0, method="nearest"),
        "p5": np.percentile(y, 5, axis=0, method="nearest"),
        "p95": np.percentile(y, 95, axis=0, method="nearest"),
    }


def _measured_summary(rows: list[dict[str, Any]], key: str, flag: str) -> dict[str, np.ndarray]:
    """:func:`_summary` of a compensation time over the plants where it was measurable
    (``flag``), with ``share``, the fraction of all plants where it was (a diverged run is
    not); median NaN where it was measurable on none."""
    x, ok = _column(rows, key), _column(rows, flag) == 1.0
    out = {k: np.full(3, np.nan) for k in ("median", "p5", "p95")}
    for j in range(3):
        if ok[:, j].any():
            sj = _summary(x[ok[:, j], j : j + 1])
            for k in out:
                out[k][j] = sj[k][0]
    out["share"] = ok.mean(axis=0) if len(rows) else np.zeros(3)
    out["plants"] = np.full(3, float(len(rows)))
    return out


def _statistics(by: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    from armbench.batch import paired

    out: dict[str, Any] = {"summary": {}, "paired": {}, "failures": {}}
    for label, rows in by.items():
        out["summary"][label] = {k: _summary(_column(rows, k)) for k in METRIC_KEYS}
        out["summary"][label]["comp"] = _measured_summary(rows, "comp", "measurable")
        out["summary"][label]["comp_meas"] = _measured_summary(rows, "comp_meas", "measurable_meas")
        out["failures"][label] = sum(r["status"] != "ok" for r in rows)
    for key in ("rms", "comp"):
        cols: dict[str, list[Any]] = {"run_id": [], "point": [], "controller": [], "sample": [],
                                      "status": []}  # fmt: skip
        for j in range(3):
            cols[f"{key}_{j}"] = []
        for label, rows in by.items():
            for r in rows:
                cols["run_id"].append(f"{label}/{r['index']}")
                cols["point"].append(0)
                cols["controller"].append(label)
                cols["sample"].append(r["index"])
                cols["status"].append(r["status"])
                vals = r["metrics"][key] if r["status"] == "ok" else [math.nan] * 3
                for j in range(3):
                    v = float(vals[j])
                    cols[f"{key}_{j}"].append(1e6 if math.isinf(v) else v)  # inf ranks last
        out["paired"][key] = paired(cols, metric=key) if len(by) > 1 else []
    return out


def _cell(s: dict[str, np.ndarray], j: int, scale: float = 1.0, fmt: str = "{:.4f}") -> str:
    def f(v: float) -> str:
        return "never" if math.isinf(v) else fmt.format(v * scale)

    share = ""
    if "share" in s:  # a compensation time: on how many plants it could be measured
        k, n = round(float(s["share"][j] * s["plants"][j])), int(s["plants"][j])
        if math.isnan(s["median"][j]):
            return f"not measurable (0/{n})"
        share = f" ({k}/{n} measurable)"
    return f"{f(s['median'][j])} [{f(s['p5'][j])}, {f(s['p95'][j])}]{share}"


def _paper6(label: str, j: int) -> str:
    if label not in PAPER_TABLE6:
        return "-"
    rms, rsd, ia = PAPER_TABLE6[label][j]
    mark = " (0.0100?)" if (label, j) == ("MPC+G", 0) else ""
    return f"{rms:.4f}{mark} / {ia:.4f}"


def _ranking(stats: dict[str, Any], key: str) -> list[list[Any]]:
    """Per joint: the controller with the lowest median and, against each other one, the
    share of held-out plants where it is better and the paired verdict."""
    out = []
    summ = stats["summary"]
    for j, jn in enumerate(JOINTS):
        med = {k: float(v[key]["median"][j]) for k, v in summ.items()}
        best = min(med, key=med.get)
        for e in stats["paired"][key]:
            if e["joint"] != j or best not in (e["a"], e["b"]):
                continue
            other = e["b"] if e["a"] == best else e["a"]
            wins = e.get("a_wins", math.nan)
            if e["b"] == best:
                wins = 1.0 - wins if not math.isnan(wins) else wins
            lo, hi = e.get("mean_diff_ci", (math.nan, math.nan))
            sign = 1.0 if e["a"] == best else -1.0
            lo, hi = sorted((sign * lo, sign * hi))
            out.append([jn, best, other, float(wins), f"[{lo:.2e}, {hi:.2e}]",
                        float(e.get("p_value", math.nan)), e.get("better", "n/a")])  # fmt: skip
    return out


def _tables(
    stats: dict[str, Any],
    by: dict[str, list[dict[str, Any]]],
    gains: str,
    plant: str,
    sensing: str,
    plants: int,
) -> list[dict[str, Any]]:
    S = stats["summary"]
    labels = list(by)
    where = f"{plants} held-out {plant} plants, {sensing} sensing, {gains} gains"
    t6 = {
        "title": f"Table 6 layout: RMS of the true error [rad], median [5th, 95th] ({where})",
        "columns": ["Controller", *JOINTS],
        "rows": [[k, *(_cell(S[k]["rms"], j) for j in range(3))] for k in labels],
        "best": [None, None, None, None],
    }
    t6m = {
        "title": "RMS of the measured error (what the encoders show) [rad], median [5th, 95th]",
        "columns": ["Controller", *JOINTS],
        "rows": [[k, *(_cell(S[k]["rms_meas"], j) for j in range(3))] for k in labels],
        "best": [None, None, None, None],
    }
    ia = {
        "title": "IA (Willmott) and RSD, medians (reported, not used to rank)",
        "columns": ["Controller", *(f"{j} IA" for j in JOINTS), *(f"{j} RSD" for j in JOINTS)],
        "rows": [
            [
                k,
                *(float(S[k]["ia"]["median"][j]) for j in range(3)),
                *(float(S[k]["rsd"]["median"][j]) for j in range(3)),
            ]
            for k in labels
        ],  # fmt: skip
        "best": [None] + ["max"] * 3 + ["min"] * 3,
    }
    p6 = {
        "title": "Table 6 of the paper: RMS / IA (base MPC+G: a likely misprint of 0.0100)",
        "columns": ["Controller", *JOINTS],
        "rows": [[k, *(_paper6(k, j) for j in range(3))] for k in PAPER_TABLE6],
        "best": [None, None, None, None],
    }
    t7 = {
        "title": f"Table 7 layout: compensation time [s] (band {REL_BAND:.0%} of the peak, "
        "never below the negligible-step floor; to the response's final level), median "
        "[5th, 95th] over the plants where it was measurable (peak > "
        f"{FLOOR_FACTOR:g}x the floor and >= {FLOOR_COUNTS:g} encoder counts)",
        "columns": ["Controller", *JOINTS],
        "rows": [[k, *(_cell(S[k]["comp"], j, fmt="{:.3f}") for j in range(3))] for k in labels],
        "best": [None, None, None, None],
    }
    t7m = {
        "title": "Compensation time of the measured error (as the encoders show it) [s], "
        "median [5th, 95th]",
        "columns": ["Controller", *JOINTS],
        "rows": [
            [k, *(_cell(S[k]["comp_meas"], j, fmt="{:.3f}") for j in range(3))] for k in labels
        ],
        "best": [None, None, None, None],
    }
    pk = {
        "title": "Peak disturbance-induced error |e - e_undisturbed| [mrad], median [5th, 95th]",
        "columns": ["Controller", *JOINTS],
        "rows": [[k, *(_cell(S[k]["peak"], j, 1e3, "{:.3f}") for j in range(3))] for k in labels],
        "best": [None, None, None, None],
    }
    p7 = {
        "title": "Table 7 of the paper [s]",
        "columns": ["Controller", *JOINTS],
        "rows": [[k, *PAPER_TABLE7[k]] for k in PAPER_TABLE7],
        "best": [None, "min", "min", "min"],
    }
    volt = {
        "title": "Voltage: total variation [V/s] and share of samples at the 19.1 V limit, medians",
        "columns": ["Controller", *(f"{j} TV" for j in JOINTS), *(f"{j} at limit" for j in JOINTS)],
        "rows": [
            [
                k,
                *(float(S[k]["tv"]["median"][j]) for j in range(3)),
                *(float(S[k]["at_limit"]["median"][j]) for j in range(3)),
            ]
            for k in labels
        ],  # fmt: skip
        "best": [None] + ["min"] * 6,
    }
    rank = {
        "title": "Paired ranking on the held-out plants: the best median RMS per joint against "
        "each other controller (share of plants it wins, bootstrap 95 % CI of the mean "
        "difference [rad], Wilcoxon p, verdict)",
        "columns": ["Joint", "best", "vs", "wins", "95 % CI", "p", "verdict"],
        "rows": _ranking(stats, "rms"),
        "best": [None] * 7,
    }
    osc = {
        "title": f"Oscillation above {OSC_EDGE:g}x the path's band (the run without the step): "
        "frequency [Hz] of the largest peak and its share of the error RMS; of the voltage "
        "the same, medians",
        "columns": [
            "Controller",
            *(f"{j} error" for j in JOINTS),
            *(f"{j} voltage" for j in JOINTS),
        ],
        "rows": [
            [
                k,
                *(_osc_cell(S[k], "osc_f", "osc_share", j) for j in range(3)),
                *(_osc_cell(S[k], "osc_v_f", "osc_v_share", j) for j in range(3)),
            ]
            for k in labels
        ],  # fmt: skip
        "best": [None] * 7,
    }
    fail = {
        "title": "Diverged runs (of the held-out plants)",
        "columns": ["Controller", "diverged"],
        "rows": [[k, int(stats["failures"][k])] for k in labels],
        "best": [None, "min"],
    }
    return [t6, t6m, ia, p6, t7, t7m, pk, p7, volt, osc, rank, fail]


def _osc_cell(s: dict[str, Any], fkey: str, skey: str, j: int) -> str:
    f, share = float(s[fkey]["median"][j]), float(s[skey]["median"][j])
    return "-" if math.isnan(f) or math.isinf(f) else f"{f:.1f} Hz, {share:.0%}"


def _notes(stats: dict[str, Any], short: bool) -> str:
    if short:
        return "Short variant: 3 s of the path, the step at 1.5 s."
    S = stats["summary"]
    lines = ["Goal check (medians over the held-out plants against the paper's best):", ""]
    for j, jn in enumerate(JOINTS):
        rms = {k: float(v["rms"]["median"][j]) for k, v in S.items()}
        comp = {k: float(v["comp"]["median"][j]) for k, v in S.items()}
        comp = {k: c for k, c in comp.items() if not math.isnan(c)}  # measurable somewhere
        kb = min(rms, key=rms.get)
        if not comp:
            lines.append(
                f"- {jn}: best RMS {rms[kb]:.4f} rad ({kb}) vs paper {PAPER_BEST_RMS[j]:.4f}; "
                "the compensation time is not measurable for any controller (the step's "
                "effect does not stand out of the loop's own floor)"
            )
            continue
        kc = min(comp, key=comp.get)
        pr, pc = PAPER_BEST_RMS[j], PAPER_BEST_COMP[j]
        lines.append(
            f"- {jn}: best RMS {rms[kb]:.4f} rad ({kb}) vs paper {pr:.4f} "
            f"({'beats' if rms[kb] < pr else f'misses by x{rms[kb] / pr:.2f}'}); "
            f"best compensation {comp[kc]:.3f} s ({kc}) vs paper {pc:.2f} s "
            f"({'beats' if comp[kc] < pc else 'misses by ' + f'{comp[kc] - pc:+.3f} s'})"
        )
    lines += ["", f"Limit cycles (above {OSC_EDGE:g}x the path's band, median over the plants):"]
    flagged = [
        f"- {k}, {jn}: {float(v['osc_f']['median'][j]):.1f} Hz holds "
        f"{float(v['osc_share']['median'][j]):.0%} of the error RMS"
        for k, v in S.items()
        for j, jn in enumerate(JOINTS)
        if float(v["osc_share"]["median"][j]) >= OSC_FLAG
    ]
    lines += flagged or [f"- none holds {OSC_FLAG:.0%} of a joint's error RMS or more"]
    return "\n".join(lines)


def plant() -> Robot:
    """The controllers' nominal arm (kept for callers of the earlier study)."""
    return nominal_model()


def encoder_counts(robot: Robot) -> np.ndarray:
    """One encoder count per joint [rad]."""
    return np.array([1.0 / a.counts_per_joint_rad for a in robot.actuators])


__all__ = [
    "CONTROLLERS",
    "ROWS",
    "SPACES",
    "controller",
    "evaluate",
    "identify",
    "objective",
    "retune_gains",
    "run",
    "scenario",
    "tune",
]
