"""Microseconds per control step of the SCORBOT study's four controllers (warm calls,
replayed along each controller's short study run: :func:`armbench.sim.timing.controller_step_time`)
beside one raw ``pinocchio.rnea`` call, and the study's wall time.

    python benchmarks/bench_study.py [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time
import timeit

import numpy as np
import pinocchio as pin

from armbench.sim.timing import controller_step_time, machine
from armbench.studies import scorbot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=str, default=None, help="write the figures here")
    args = ap.parse_args()
    robot = scorbot.plant()
    q = np.array([0.3, 0.5, 1.2])
    data = robot.model.createData()
    rnea = (
        min(timeit.repeat(lambda: pin.rnea(robot.model, data, q, q, q), number=2000, repeat=20))
        / 2000
        * 1e6
    )
    t0 = time.perf_counter()
    study = scorbot.run()
    wall = time.perf_counter() - t0
    print("machine:", ", ".join(f"{k} {v}" for k, v in machine().items()))
    print(f"raw pinocchio.rnea (SCORBOT): {rnea:.2f} us")
    print(f"{'controller':18s} {'median us':>10s} {'p99 us':>8s} {'x rnea':>7s}")
    steps = {}
    for label in study.results:
        sc = scorbot.scenario(label, short=True)
        s = controller_step_time(None, sc, samples=2000, label=label)
        steps[label] = {"median_us": s.median_us, "p99_us": s.p99_us}
        print(f"{label:18s} {s.median_us:10.1f} {s.p99_us:8.1f} {s.median_us / rnea:7.1f}")
    print(
        f"study wall time (4 controllers, 24 s each, plus branched undisturbed runs): {wall:.2f} s"
    )
    if args.json:
        out = {"machine": machine(), "rnea_us": rnea, "step_us": steps, "study_wall_s": wall}
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
