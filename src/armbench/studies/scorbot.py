"""The SCORBOT study: four controllers on the SCORBOT-ER V plus, as in the paper.

Source: ``shared/sources/paper-scorbot-four-controllers.txt`` ("the paper"). The arm
(Table 1, Pittman GM9413 motors, gears and belts: ``armbench.robots.scorbot``) tracks a 24 s
Cartesian path turned into joint references by the analytic IK
(:mod:`armbench.studies.scorbot_path`), and a 2 N m torque step hits the elbow at t = 13 s.
Every controller commands motor voltage within +-19.1 V through the same motor model:

* PID: the discrete velocity-form PID with back-calculation anti-windup, Eq. (11);
* Fuzzy: per-joint Mamdani controllers with the universes and terms of Table 4, in the
  incremental form (the rules give the voltage's rate of change, so that with inputs e,
  e', e'' the controller is a fuzzy PID and rejects a constant disturbance);
* MPC+G: per-joint predictive control, Eqs. (9)-(10), horizons of Table 3, with gravity
  compensation through the exact inverse of the motor and belt model;
* Computed torque: Eq. (6) (here with a PID outer loop) whose torque goes to the motors
  through the inverse actuator model (:class:`armbench.controllers.voltage_drive.VoltageDrive`).

Sensors: 96-count encoders on the motor shafts (one count is 0.41 mrad on the base and
0.51 mrad on shoulder and elbow at the joint) and tachometer velocities.

Indexes: RMS, RSD and Willmott's IA (Eqs. 12-14) per joint over the whole run (Table 6)
and the disturbance compensation time (Table 7). The paper does not define the latter;
here it is the time from the onset (13 s) until the *disturbance-induced* error, the
difference between the run with the step and the same run without it (the undisturbed
run branched at the step: :func:`armbench.simulation.simulate_branches`, so the two share
their history exactly), re-enters and stays in a band of max(5 % of its peak, two encoder counts)
(:func:`armbench.metrics.compensation_time`). Subtracting the undisturbed run separates
the disturbance's effect from the tracking error, which a band around the pre-disturbance
error would confuse.

Two gain sets: ``"tuned"`` (the default: each controller tuned on this plant by a
documented sweep, see docs/scorbot-study.md) and ``"published"`` (the paper's Tables 2-5
as printed, with the Table 4 universes unscaled and no gravity feed-forward in the fuzzy
controller).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from typing import Any

import numpy as np

from .. import metrics as M
from ..controllers.base import Controller
from ..errors import ValidationError
from ..events import TorqueStep
from ..result import Result
from ..robot import Robot
from ..sensors import Sensors
from ..simulation import Scenario, simulate_branches
from .base import StudyResult
from .scorbot_path import joint_reference

NAME = "scorbot"
TITLE = "SCORBOT-ER V plus: PID, fuzzy, MPC+G and computed torque under a 2 N m elbow step"
CONTROLLERS = ("PID", "Fuzzy", "MPC+G", "Computed torque")
JOINTS = ("Base", "Shoulder", "Elbow")
T_DIST, JOINT_DIST, TAU_DIST = 13.0, 2, 2.0
DURATION = 24.0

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
PAPER_TABLE7 = {
    "PID": (1.15, 0.99, 1.02),
    "Fuzzy": (1.28, 0.35, 0.44),
    "MPC+G": (0.45, 0.14, 0.42),
    "Computed torque": (1.7, 0.47, 0.46),
}

# tuned gains (docs/scorbot-study.md has the sweeps that chose them)
PID_SCALE = 16.0  # Table 5's Kp x16 (Ti, Td, KT as published), derivative from the tachometer
FUZZY_INPUT_GAIN = ((4.0, 8.0, 1.0), (4.0, 40.0, 1.0), (4.0, 8.0, 1.0))
FUZZY_OUTPUT_GAIN = 100.0  # [1/s], incremental form
CT_WN = 120.0  # outer-loop natural frequency [rad/s]: Kp = wn^2, Kv = 2 wn, Ki = Kp Kv / 8
MPC_DELTA, MPC_LAMBDA = 1e7, 1.0


def plant() -> Robot:
    from ..robots import load

    return load("scorbot-er-v-plus")


def controller(label: str, model: Robot, gains: str = "tuned") -> Controller:
    """The study's controller ``label`` (one of CONTROLLERS) with the ``gains`` set."""
    from ..controllers.computed_torque import ComputedTorque
    from ..controllers.fuzzy import FuzzyController
    from ..controllers.mpc import MPCGravity
    from ..controllers.pid import PID
    from ..controllers.voltage_drive import VoltageDrive

    if gains not in ("tuned", "published"):
        raise ValidationError("gains", f"must be 'tuned' or 'published', got {gains!r}")
    pub = gains == "published"
    if label == "PID":
        if pub:
            return PID.scorbot_table5(model=model)
        return PID.scorbot_table5(model=model, scale=PID_SCALE, derivative_source="measured")
    if label == "Fuzzy":
        if pub:
            return FuzzyController(form="incremental", output_gain=FUZZY_OUTPUT_GAIN)
        return FuzzyController(
            form="incremental",
            output_gain=FUZZY_OUTPUT_GAIN,
            gravity_compensation=True,
            model=model,
            input_gain=FUZZY_INPUT_GAIN,
        )
    if label == "MPC+G":
        if pub:
            return MPCGravity.scorbot(model)
        return MPCGravity.scorbot(model, delta=MPC_DELTA, lam=MPC_LAMBDA)
    if label == "Computed torque":
        if pub:
            return VoltageDrive(ComputedTorque.scorbot_table2(model), model)
        Kp = CT_WN**2
        Kv = 2 * CT_WN
        return VoltageDrive(
            ComputedTorque(model=model, Kp=[Kp] * 3, Kd=[Kv] * 3, Ki=[Kp * Kv / 8] * 3), model
        )
    raise ValidationError("controller", f"unknown study controller {label!r}; known: {CONTROLLERS}")


def scenario(
    label: str,
    *,
    gains: str = "tuned",
    short: bool = False,
    disturbance: bool = True,
    sensors: Sensors | None = None,
) -> Scenario:
    """The scenario of one controller. ``short``: the first 3 s with the step at 1.5 s
    (the test-suite variant)."""
    robot = plant()
    duration, t_d = (3.0, 1.5) if short else (DURATION, T_DIST)
    events = (TorqueStep(t=t_d, joint=JOINT_DIST, torque=TAU_DIST),) if disturbance else ()
    return Scenario(
        robot=robot,
        controller=controller(label, robot, gains),
        reference=joint_reference(),
        duration=duration,
        events=events,
        sensors=sensors or Sensors(quantize=True, velocity="true"),
        name=f"scorbot {label} ({gains}{', no disturbance' if not disturbance else ''})",
    )


def _run_one(args: tuple[str, str, bool]) -> tuple[Result, Result]:
    """(disturbed, undisturbed) runs of one controller: the undisturbed run, branched at
    the step into the disturbed one, so both share their history exactly."""
    label, gains, short = args
    base = scenario(label, gains=gains, short=short, disturbance=False)
    dist = scenario(label, gains=gains, short=short).replace(
        robot=base.robot, controller=base.controller, reference=base.reference
    )
    undisturbed, br = simulate_branches(base, {"d": dist}, at=dist.events[0].t)
    return br["d"], undisturbed  # plain data with their summaries: a light pipe


def _run_all(jobs: list[tuple[str, str, bool]], workers: int) -> list[tuple[Result, Result]]:
    if workers > 1 and len(jobs) > 1 and "fork" in mp.get_all_start_methods():
        with mp.get_context("fork").Pool(workers) as pool:
            return pool.map(_run_one, jobs, chunksize=1)
    return [_run_one(j) for j in jobs]


def encoder_counts(robot: Robot) -> np.ndarray:
    """One encoder count per joint [rad]."""
    return np.array([1.0 / a.counts_per_joint_rad for a in robot.actuators])


def compensation_band(robot: Robot) -> np.ndarray:
    """The absolute band of the compensation time: two encoder counts per joint. Each run
    may sit a count either side of its own equilibrium (quantized integral action limit
    cycles), so two runs can differ by two counts with no disturbance effect left."""
    return 2.0 * encoder_counts(robot) * (1 + 1e-9)


def run(
    *,
    short: bool = False,
    gains: str = "tuned",
    controllers: tuple[str, ...] = CONTROLLERS,
    workers: int | None = None,
) -> StudyResult:
    """Run the study; returns the results and the Table 6 / Table 7 layouts."""
    for c in controllers:
        if c not in CONTROLLERS:
            raise ValidationError("controllers", f"unknown {c!r}; known: {', '.join(CONTROLLERS)}")
    workers = workers or min(2, os.cpu_count() or 1)
    # the predictive controller is the slowest: start it first so the workers finish together
    cost = {"MPC+G": 0, "Computed torque": 1, "Fuzzy": 2, "PID": 3}
    order = sorted(controllers, key=lambda c: cost[c])
    jobs = [(c, gains, short) for c in order]
    if "Fuzzy" in controllers:  # tabulate the surfaces once, before the workers fork
        from ..controllers.fuzzy import FuzzyController

        FuzzyController.scorbot().surfaces()
    joint_reference()
    outs = _run_all(jobs, workers)
    robot = plant()
    band = compensation_band(robot)
    t_d = 1.5 if short else T_DIST
    results: dict[str, Result] = {}
    comp: dict[str, np.ndarray] = {}
    peak: dict[str, np.ndarray] = {}
    by_job = {j[0]: pair for j, pair in zip(jobs, outs, strict=True)}
    for label in controllers:
        results[label] = by_job[label][0]
    for label in controllers:
        res = by_job[label][1]
        d = results[label].e - res.e
        comp[label] = np.array(
            [
                M.compensation_time(results[label].t, d[:, j], t_d, abs_band=band[j])
                for j in range(3)
            ]
        )
        peak[label] = np.abs(d[results[label].t >= t_d]).max(axis=0)
        results[label].meta["compensation_time"] = comp[label].tolist()
        results[label].meta["disturbance_peak"] = peak[label].tolist()
    tables = _tables(results, comp, peak, gains)
    return StudyResult(
        name=NAME,
        title=TITLE
        + (" (short variant)" if short else "")
        + ("" if gains == "tuned" else " - published gains"),
        results=results,
        tables=tables,
        notes=_notes(results, comp, short),
        extra={"compensation_time": comp, "disturbance_peak": peak, "gains": gains, "short": short},
    )


def _tables(
    results: dict[str, Result],
    comp: dict[str, np.ndarray],
    peak: dict[str, np.ndarray],
    gains: str,
) -> list[dict[str, Any]]:
    cols = ["Controller"] + [f"{j} {m}" for j in JOINTS for m in ("RMS", "RSD", "IA")]
    best = [None] + ["min", "min", "max"] * 3
    rows = []
    for label, res in results.items():
        m = M.tracking_table(res.q_ref, res.q)
        rows.append([label] + [float(m[k][j]) for j in range(3) for k in ("rms", "rsd", "ia")])
    t6 = {
        "title": f"Table 6 layout: performance indexes ({gains} gains) [rad]",
        "columns": cols,
        "rows": rows,
        "best": best,
    }
    paper6 = {
        "title": "Table 6 of the paper, for comparison [rad]",
        "columns": cols,
        "rows": [
            [k] + [v for jt in PAPER_TABLE6[k] for v in jt] for k in results if k in PAPER_TABLE6
        ],
        "best": best,
    }
    t7 = {
        "title": f"Table 7 layout: disturbance compensation time ({gains} gains) [s]",
        "columns": ["Controller", *JOINTS],
        "rows": [[k, *map(float, v)] for k, v in comp.items()],
        "best": [None, "min", "min", "min"],
    }
    paper7 = {
        "title": "Table 7 of the paper, for comparison [s]",
        "columns": ["Controller", *JOINTS],
        "rows": [[k, *PAPER_TABLE7[k]] for k in results if k in PAPER_TABLE7],
        "best": [None, "min", "min", "min"],
    }
    pk = {
        "title": "Peak disturbance-induced error |e - e_undisturbed| after the step [mrad]",
        "columns": ["Controller", *JOINTS],
        "rows": [[k, *(1e3 * v).tolist()] for k, v in peak.items()],
        "best": [None, "min", "min", "min"],
    }
    sat = {
        "title": "Samples at the voltage or current limit [fraction]",
        "columns": ["Controller", *JOINTS],
        "rows": [[k, *map(float, M.saturated_fraction(r.saturated))] for k, r in results.items()],
        "best": [None, "min", "min", "min"],
    }
    return [t6, paper6, t7, paper7, pk, sat]


def _notes(results: dict[str, Result], comp: dict[str, np.ndarray], short: bool) -> str:
    if short or not results:
        return "Short variant: 3 s of the path, the step at 1.5 s."
    lines = ["Goal check against the best of the paper's Tables 6 and 7, per joint:", ""]
    for j, jn in enumerate(JOINTS):
        rms = {k: float(np.sqrt(np.mean(r.e[:, j] ** 2))) for k, r in results.items()}
        kb = min(rms, key=rms.get)
        p_rms = min(PAPER_TABLE6[k][j][0] for k in PAPER_TABLE6)
        cts = {k: float(v[j]) for k, v in comp.items()}
        kc = min(cts, key=cts.get)
        p_ct = min(PAPER_TABLE7[k][j] for k in PAPER_TABLE7)
        lines.append(
            f"- {jn}: best RMS {rms[kb]:.5f} rad ({kb}) vs paper best {p_rms:.4f}; "
            f"best compensation time {cts[kc]:.3f} s ({kc}) vs paper best {p_ct:.2f} s"
            + (
                " (0: the step never moved the error by more than two encoder counts)"
                if cts[kc] == 0
                else ""
            )
        )
    ia_min = min(float(M.ia(r.q_ref[:, j], r.q[:, j])) for r in results.values() for j in range(3))
    lines.append(f"- lowest IA of any joint and controller: {ia_min:.5f} (goal >= 0.999)")
    return "\n".join(lines)
