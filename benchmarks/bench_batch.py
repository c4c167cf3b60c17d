"""Batch throughput: Monte Carlo samples of the 24 s SCORBOT run under the study's PID
(Table 5 gains), on 1 and 2 local workers, in one process.

    python benchmarks/bench_batch.py [--samples 200] [--goal 1000] [--json out.json]

Figures (ratios against the 1-worker baseline measured here, so they hold on any machine):

* speed-up = throughput(2 workers) / throughput(1 worker); target >= 1.8 on 2 cores;
* overhead = 1 - (sum of the runs' own times) / (workers x wall): what scheduling, result
  transfer and Parquet storage cost beside the runs (a run's own time is scenario build,
  simulation, metrics and error trace, measured inside the worker); target <= 5 %;
* goal: ``--goal`` samples on 2 workers in at most 120 s wall (0 skips it).

Gates: every run must finish ``ok`` and the 1- and 2-worker tables must be equal (rows
do not depend on the number of workers). The speed targets are reported, not gated: the
machine's 2 cores may be shared.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from armbench import batch
from armbench.io.scenarios import read_document
from armbench.sim.timing import machine

HERE = Path(__file__).resolve().parent
UNCERTAINTY = {
    "robot.links[1].mass": "+-20%",
    "robot.links[2].mass": "+-20%",
    "robot.links[1].Fv": "+-30%",
    "robot.links[1].actuator.motor.R": "+-10%",
    "sensors.noise_q": "uniform(0, 1e-4)",
    "events[0].torque": "uniform(1.5, 2.5)",
}


def scenario_doc() -> dict:
    doc = read_document(HERE.parent / "examples" / "scorbot-study.toml")
    doc["controllers"] = [c for c in doc["controllers"] if c["name"] == "pid"]
    return doc


def run(doc: dict, samples: int, workers: int, root: Path) -> tuple[batch.BatchResult, float]:
    out = root / f"w{workers}-n{samples}"
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    res = batch.monte_carlo(doc, UNCERTAINTY, samples, seed=7, out=out, workers=workers)
    return res, time.perf_counter() - t0


def figures(res: batch.BatchResult, wall: float, workers: int) -> dict:
    own = sum(res.table.column("elapsed_s").to_pylist())
    n = res.table.num_rows
    return {
        "workers": workers,
        "runs": n,
        "wall_s": wall,
        "runs_per_s": n / wall,
        "run_s_mean": own / n,
        "overhead": 1 - own / (workers * wall),
        "failures": res.failures(),
    }


def same_rows(a: batch.BatchResult, b: batch.BatchResult) -> bool:
    ta = a.table.drop_columns(["elapsed_s"])
    tb = b.table.drop_columns(["elapsed_s"])
    return ta.equals(tb)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--goal", type=int, default=1000, help="samples for the 120 s goal (0: skip)")
    ap.add_argument("--json", type=str, default=None, help="write the figures here")
    args = ap.parse_args()
    doc = scenario_doc()
    root = Path(tempfile.mkdtemp(prefix="bench-batch-"))
    try:
        # warm-up: compiles (or loads) the kernels once, outside the timings
        batch.monte_carlo(doc, UNCERTAINTY, 2, seed=7, out=root / "warm", workers=0)
        r1, w1 = run(doc, args.samples, 1, root)
        r2, w2 = run(doc, args.samples, 2, root)
        f1, f2 = figures(r1, w1, 1), figures(r2, w2, 2)
        speedup = f2["runs_per_s"] / f1["runs_per_s"]
        goal = None
        if args.goal:
            rg, wg = run(doc, args.goal, 2, root)
            goal = figures(rg, wg, 2)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(
        "machine:", ", ".join(f"{k} {v}" for k, v in machine().items()), f"cores {os.cpu_count()}"
    )
    print(f"{args.samples} samples of the 24 s SCORBOT run, PID (Table 5), 6 uncertain parameters")
    print(f"{'workers':>7s} {'wall s':>8s} {'runs/s':>8s} {'run s':>7s} {'overhead':>9s}")
    for f in (f1, f2):
        print(
            f"{f['workers']:7d} {f['wall_s']:8.2f} {f['runs_per_s']:8.2f} "
            f"{f['run_s_mean']:7.3f} {100 * f['overhead']:8.1f}%"
        )
    print(f"speed-up 2 vs 1 worker: {speedup:.2f}x (target >= 1.8)")
    print(f"overhead at 2 workers: {100 * f2['overhead']:.1f} % (target <= 5 %)")
    if goal:
        print(
            f"goal: {goal['runs']} samples on 2 workers in {goal['wall_s']:.1f} s "
            f"({'met' if goal['wall_s'] <= 120 else 'NOT met'}: <= 120 s)"
        )
    same = same_rows(r1, r2)
    print(f"1-worker table == 2-worker table: {same}")
    if args.json:
        Path(args.json).write_text(
            json.dumps(
                {"one": f1, "two": f2, "speedup": speedup, "goal": goal, "same_rows": same},
                indent=2,
            )
        )
    bad = f1["failures"] + f2["failures"] + (goal["failures"] if goal else 0)
    if bad or not same:
        print(f"FAILED: {bad} failed runs, tables equal: {same}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
