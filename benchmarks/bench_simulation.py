"""Simulation speed: the full SCORBOT plant as a real-time factor, and the per-sample
overhead of the Python-controller path.

    .venv/bin/python benchmarks/bench_simulation.py [--rounds 7] [--json out.json]

1. The full SCORBOT-ER V plus plant of the SCORBOT study (voltage-commanded DC motors,
   gears, joint friction, 96-count encoders, the 2 N m elbow step at 13 s) under the
   study's PID (``armbench.studies.scorbot_paper.pid_table5``, tuned gains): 24 s at
   1 kHz, as simulated seconds per CPU second. Target 220x real time, goal 500x. Beside
   it, the same run on the realistic plant (target <= 1.1x the rigid one) and contact
   against free motion on the 2-link arm (target <= 1.2x).
2. The Python-controller path: a minimal PD written as a plain Python ``Controller``
   (no ``compiled_step``, so the simulator calls its ``step`` every sample) on the
   like-for-like case of ``bench_vs_mujoco.py`` (torque PD, ideal sensors, 24 s). Its run
   time minus (a) the same run under armbench's own PD, whose step the simulator can
   compile (the plant, sensing and logging without any Python per sample), minus (b) the
   time of the Python controller's ``step`` calls alone (the same number of calls, same
   arguments, in a plain loop), per sample, is the loop's own overhead. Target <= 3 us.
   Both controllers compute the same law, so their trajectories must agree to 1e-12
   (checked; exit status 1 if not).

Timing: CPU time (``time.process_time``), numba compilation excluded (a warm-up run of
each case first), cases interleaved within each round, the median of the rounds.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

import armbench as ab
from armbench.control.base import Controller, Measurement, Reference

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_vs_mujoco as lfl  # noqa: E402  (the like-for-like case, one definition)

RTF_TARGET, RTF_GOAL, OVERHEAD_TARGET_US = 220.0, 500.0, 3.0
REALISTIC_TARGET, CONTACT_TARGET = 1.1, 1.2  # per sample, against the rigid / free run


@dataclasses.dataclass(frozen=True, eq=False)
class PythonPD(Controller):
    """tau = Kp (q_ref - q) + Kd (qd_ref - qd) in plain Python: no compiled step (``Ts``
    and ``output_kind`` are the base class's: 1 ms, torque)."""

    Kp: np.ndarray
    Kd: np.ndarray

    name: ClassVar[str] = "python-pd"

    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        return self.Kp * (r.q - y.q) + self.Kd * (r.qd - y.qd)


def full_plant_scenario(plant: str = "ideal") -> ab.Scenario:
    """The SCORBOT study's PID run (tuned gains, with the elbow step) on the rigid arm
    (``"ideal"``) or on the realistic two-inertia plant with backlash (``"realistic"``)."""
    from armbench.studies import scorbot

    return scorbot.scenario("PID", plant=plant)


def contact_scenarios() -> tuple[ab.Scenario, ab.Scenario]:
    """The 2-link planar arm under a torque PD, 24 s at 1 kHz, ideal sensing: free motion,
    and the same run with a wall 2 cm inside the reference posture (the tool presses on
    it for most of the run): contact's cost per sample."""
    from armbench.sim.environment import Environment

    arm = ab.robots.load("planar-2link")
    q = np.array([0.3, 0.6])
    p = arm.fk(q)[:3, 3]
    free = ab.Scenario(
        robot=arm, controller=ab.controllers.get("pd")(Kp=[400.0, 300.0], Kd=[40.0, 30.0]),
        reference=ab.trajectory.Constant(q), duration=24.0, q0=np.array([0.1, 0.3]),
        sensors=ab.Sensors.ideal(),
    )  # fmt: skip
    wall = Environment(point=tuple(p - (0.0, 0.02, 0.0)), normal=(0, 1, 0), ke=2e4, be=50.0)
    return free, free.replace(environment=wall)


def step_calls_alone(ctrl: Controller, sc: ab.Scenario) -> float:
    """CPU time of K ``ctrl.step`` calls with a realistic measurement and reference."""
    K, n = sc.n_samples, sc.robot.n
    t = np.arange(K + 1) * sc.Ts
    rq, rqd, rqdd = sc.reference.evaluate(t[:2])
    y = Measurement(q=rq[0] + 0.01, qd=rqd[0] - 0.02, qdd=np.zeros(n))
    r = Reference(q=rq[1], qd=rqd[1], qdd=rqdd[1], k=1)
    step, times = ctrl.step, t.tolist()
    t0 = time.process_time()
    for k in range(K):
        step(None, times[k], y, r)
    return time.process_time() - t0


def cpu_simulate(sc: ab.Scenario) -> tuple[float, Any]:
    t0 = time.process_time()
    res = ab.simulate(sc)
    return time.process_time() - t0, res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds (median kept)")
    ap.add_argument("--json", type=str, default=None, help="write the figures here")
    args = ap.parse_args(argv)
    if args.rounds < 5:
        ap.error("--rounds must be at least 5 (the median of 5 or more)")

    full = full_plant_scenario()
    compiled = lfl.scenario()
    python = compiled.replace(controller=PythonPD(Kp=lfl.KP, Kd=lfl.KD))
    free, contact = contact_scenarios()
    cases = {"full": full, "compiled_pd": compiled, "python_pd": python,
             "realistic": full_plant_scenario("realistic"), "free": free,
             "contact": contact}  # fmt: skip
    for sc in cases.values():  # compile / load the numba kernels
        ab.simulate(sc.replace(duration=0.05, events=()))

    times: dict[str, list[float]] = {k: [] for k in (*cases, "python_steps")}
    results: dict[str, Any] = {}
    for _ in range(args.rounds):
        for key, sc in cases.items():
            dt, results[key] = cpu_simulate(sc)
            times[key].append(dt)
        times["python_steps"].append(step_calls_alone(python.controller, python))
    med = {k: statistics.median(v) for k, v in times.items()}

    rtf = full.duration / med["full"]
    K = compiled.n_samples
    per = {k: med[k] / K * 1e6 for k in ("compiled_pd", "python_pd", "python_steps")}
    overhead = per["python_pd"] - per["compiled_pd"] - per["python_steps"]
    overhead_rounds = statistics.median(
        (p - c - s) / K * 1e6
        for p, c, s in zip(
            times["python_pd"], times["compiled_pd"], times["python_steps"], strict=True
        )
    )
    fast_path = type(compiled.controller).compiled_step is not Controller.compiled_step
    q_py, q_c = results["python_pd"].q, results["compiled_pd"].q
    diff = float(np.abs(q_py - q_c).max())
    agree = bool(np.allclose(q_py, q_c, rtol=1e-12, atol=1e-12))

    if not fast_path:  # the subtraction needs a run without Python per sample
        verdict = "n/a (armbench's PD has no compiled step yet)"
    else:
        verdict = "met" if overhead <= OVERHEAD_TARGET_US else "NOT met"

    print(f"CPU time, median of {args.rounds} interleaved rounds")
    print(
        f"0. realistic SCORBOT plant (two-inertia joints, backlash, Stribeck, delay): "
        f"{med['realistic']:.3f} s CPU, {med['realistic'] / med['full']:.2f}x the rigid plant's "
        f"(target <= {REALISTIC_TARGET:g}x: "
        f"{'met' if med['realistic'] / med['full'] <= REALISTIC_TARGET else 'NOT met'})"
    )
    print(
        f"0b. contact: 2-link arm pressing on a wall, {contact.duration:g} s: "
        f"{med['contact']:.3f} s CPU, {med['contact'] / med['free']:.2f}x the same run in "
        f"free motion (target <= {CONTACT_TARGET:g}x: "
        f"{'met' if med['contact'] / med['free'] <= CONTACT_TARGET else 'NOT met'})"
    )
    print(
        f"1. full SCORBOT plant (voltage drive, friction, encoders, elbow step), study PID, "
        f"{full.duration:g} s at 1 kHz:"
    )
    print(
        f"   {med['full']:.3f} s CPU, {med['full'] / full.n_samples * 1e6:.2f} us/sample, "
        f"{rtf:.0f}x real time (target {RTF_TARGET:.0f}x: "
        f"{'met' if rtf >= RTF_TARGET else 'NOT met'}; goal {RTF_GOAL:.0f}x: "
        f"{'met' if rtf >= RTF_GOAL else 'not yet'})"
    )
    print(f"2. Python-controller path, like-for-like SCORBOT case, {K} samples, us per sample:")
    label = f"run with armbench PD (compiled step: {fast_path})"
    print(f"   {label:52s} {per['compiled_pd']:7.2f}")
    print(f"   {'run with PythonPD (step in Python)':52s} {per['python_pd']:7.2f}")
    print(f"   {'PythonPD.step calls alone':52s} {per['python_steps']:7.2f}")
    print(
        f"   {'loop overhead = run - compiled run - step calls':52s} {overhead:7.2f} "
        f"(median of per-round figures {overhead_rounds:.2f}); target <= "
        f"{OVERHEAD_TARGET_US:g} us: {verdict}"
    )
    print(f"   PythonPD vs PD: max |dq| = {diff:.1e} rad ({'agree' if agree else 'DIFFER'})")
    if args.json:
        out = {
            "benchmark": "simulation",
            "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
            "machine": lfl.machine(),
            "rounds": args.rounds,
            "cpu_s": times,
            "median_cpu_s": med,
            "realistic_over_rigid": med["realistic"] / med["full"],
            "contact_over_free": med["contact"] / med["free"],
            "full_plant": {
                "duration_s": full.duration,
                "real_time_factor": rtf,
                "target": RTF_TARGET,
                "goal": RTF_GOAL,
            },
            "python_path": {
                "samples": K,
                "us_per_sample": per,
                "loop_overhead_us": overhead,
                "loop_overhead_us_median_of_rounds": overhead_rounds,
                "target_us": OVERHEAD_TARGET_US,
                "pd_has_compiled_step": fast_path,
                "max_abs_q_diff_rad": diff,
                "agree": agree,
            },
        }
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    return 0 if agree else 1


if __name__ == "__main__":
    raise SystemExit(main())
