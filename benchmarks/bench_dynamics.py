"""Overhead of armbench's dynamics calls over the raw Pinocchio calls they wrap.

Run ``python benchmarks/bench_dynamics.py [--number N] [--repeat R]``. For the SCORBOT-ER V
plus and the PUMA 560 it prints microseconds per call (timeit, best of R repeats of N
calls) of Robot.inverse_dynamics, forward_dynamics, mass_matrix, gravity and regressor,
beside pinocchio.rnea / aba / crba / computeGeneralizedGravity /
computeJointTorqueRegressor on the same robot.model / robot.data, and the difference.
Both arms have joint friction, which inverse and forward dynamics add on top of the
rigid-body call. Budget: no public call more than 1.5 us slower than its raw counterpart.
"""

from __future__ import annotations

import argparse
import json
import platform
import timeit
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from armbench.model import robots

BUDGET_US = 1.5


def best_us(fn: Callable[[], object], number: int, repeat: int) -> float:
    # short repeats fit in one scheduler time slice, so the best of many is a quiet one
    # even on a loaded machine
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def bench(name: str, number: int, repeat: int) -> list[tuple[str, str, float, float]]:
    robot = robots.load(name)
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(0)
    q = rng.uniform(robot.q_min, robot.q_max)
    qd = rng.uniform(-1.0, 1.0, robot.n)
    qdd = rng.uniform(-1.0, 1.0, robot.n)
    tau = robot.inverse_dynamics(q, qd, qdd)
    pairs: list[tuple[str, Callable[[], object], str, Callable[[], object]]] = [
        (
            "inverse_dynamics",
            lambda: robot.inverse_dynamics(q, qd, qdd),
            "rnea",
            lambda: pin.rnea(model, data, q, qd, qdd),
        ),
        (
            "forward_dynamics",
            lambda: robot.forward_dynamics(q, qd, tau),
            "aba",
            lambda: pin.aba(model, data, q, qd, tau),
        ),
        ("mass_matrix", lambda: robot.mass_matrix(q), "crba", lambda: pin.crba(model, data, q)),
        (
            "gravity",
            lambda: robot.gravity(q),
            "computeGeneralizedGravity",
            lambda: pin.computeGeneralizedGravity(model, data, q),
        ),
        (
            "regressor",
            lambda: robot.regressor(q, qd, qdd),
            "computeJointTorqueRegressor",
            lambda: pin.computeJointTorqueRegressor(model, data, q, qd, qdd),
        ),
    ]
    rows = []
    for api, fn, raw, fn_raw in pairs:
        fn(), fn_raw()  # warm up
        # interleave so that drifts in clock speed hit both alike
        t_api, t_raw = [], []
        for _ in range(repeat):
            t_raw.append(best_us(fn_raw, number, 1))
            t_api.append(best_us(fn, number, 1))
        rows.append((api, raw, min(t_api), min(t_raw)))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--number", type=int, default=500, help="calls per repeat")
    ap.add_argument("--repeat", type=int, default=400, help="repeats (best is kept)")
    ap.add_argument("--json", type=str, default=None, help="write the figures here")
    args = ap.parse_args()
    print(
        f"python {platform.python_version()}, pinocchio {pin.__version__}, "
        f"numpy {np.__version__}, {platform.machine()}; best of {args.repeat} x "
        f"{args.number} calls, microseconds per call"
    )
    over = []
    table: dict[str, dict[str, dict[str, float | str]]] = {}
    for name in ("scorbot-er-v-plus", "puma560"):
        print(f"\n{name}")
        print(f"  {'armbench':18s} {'us':>7s}   {'pinocchio':28s} {'us':>7s}   {'diff':>6s}")
        table[name] = {}
        for api, raw, t_api, t_raw in bench(name, args.number, args.repeat):
            d = t_api - t_raw
            table[name][api] = {"us": t_api, "raw": raw, "raw_us": t_raw, "diff_us": d}
            flag = "  OVER BUDGET" if d > BUDGET_US else ""
            print(f"  {api:18s} {t_api:7.2f}   {raw:28s} {t_raw:7.2f}   {d:+6.2f}{flag}")
            if d > BUDGET_US:
                over.append(f"{name}.{api}")
    print(
        f"\nbudget: +{BUDGET_US} us per call; "
        + ("all within budget" if not over else "over budget: " + ", ".join(over))
    )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"budget_us": BUDGET_US, "arms": table, "over_budget": over}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
