"""Microseconds per step of the decentralized MRAC (controls 1, 2, 3) and the rule-based
supervisor on the Stanford arm's three joints, beside the PID of the same process (the
baseline: the ratio makes figures from machines under different load comparable).

Run:  .venv/bin/python benchmarks/bench_mrac.py [--reps 20000] [--json out.json]

Two figures per controller: ``step`` (the Python entry, ``controller.step(state, t, y,
r)``, what the per-sample path pays, Python call and argument unboxing included) and
``in-loop`` (the compiled kernel called ``reps`` times from a compiled loop, as the
whole-run compiled path calls it: what one sample of control costs there). Each is the best of
5 ``timeit`` repetitions after a warm-up (state set-up and numba compilation excluded),
with a realistic measurement and reference. Goal (issue 12): under 20 us per step for
three joints.
"""

from __future__ import annotations

import argparse
import json
import timeit
from typing import Any

import numpy as np

from armbench.control import Measurement, Reference, SimContext
from armbench.control.pid import PID
from armbench.model import robots
from armbench.studies import stanford_thesis
from armbench.util.jit import njit

TS = 2.5e-3


def context(n: int, K: int = 64) -> SimContext:
    t = np.arange(K) * TS
    ref_q = np.array([0.2, 1.2, 0.6]) + 0.05 * np.sin(np.outer(t, np.ones(n)) * 8.0)
    return SimContext(
        n=n, Ts=TS, q0=ref_q[0], qd0=np.zeros(n), t=t, ref_q=ref_q,
        ref_qd=0.4 * np.cos(np.outer(t, np.ones(n)) * 8.0), ref_qdd=np.zeros((K, n)),
    )  # fmt: skip


@njit
def _calls(fn, p, s, yq, yqd, yqdd, rq, rqd, rqdd, u, reps):  # pragma: no cover - numba
    for i in range(reps):
        fn(p, s, 0.1 + 1e-9 * i, yq, yqd, yqdd, rq, rqd, rqdd, u)


def time_step(ctrl: Any, reps: int) -> dict[str, float]:
    ctx = context(3)
    st = ctrl.init_state(ctx)
    rng = np.random.default_rng(0)
    y = Measurement(ctx.ref_q[1] + 1e-3 * rng.normal(size=3), ctx.ref_qd[1] + 0.01, np.zeros(3))
    r = Reference(ctx.ref_q[1], ctx.ref_qd[1], np.array([0.5, -0.3, 0.1]), k=1)
    for k in range(20):  # warm-up: compile, leave the first-sample branch
        ctrl.step(st, k * TS, y, r)
    best = min(timeit.repeat(lambda: ctrl.step(st, 0.1, y, r), number=reps, repeat=5))
    out = {"step_us": best / reps * 1e6}
    cs = ctrl.compiled_step(st)
    if cs is not None:
        u = np.zeros(3)
        args = (cs.fn, cs.params, cs.state, y.q, y.qd, y.qdd, r.q, r.qd, r.qdd, u)
        _calls(*args, 10)  # compile
        best = min(timeit.repeat(lambda: _calls(*args, reps), number=1, repeat=5))
        out["in_loop_us"] = best / reps * 1e6
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=20000)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    arm = robots.load("stanford")
    cases: dict[str, Any] = {
        "pid (baseline)": PID(Kp=100.0, Ki=10.0, Kd=5.0, Ts=TS),
        "mrac control 1 (11 par.)": stanford_thesis.mrac(1, model=arm),
        "mrac control 2 (3 par.)": stanford_thesis.mrac(2, model=arm),
        "mrac control 3 (7 par.)": stanford_thesis.mrac(3, model=arm),
        "supervisor (controls 1 + 2)": stanford_thesis.supervisor(arm),
    }
    rows = {}
    for label, ctrl in cases.items():
        reps = a.reps if "supervisor" not in label else max(1, a.reps // 10)
        rows[label] = time_step(ctrl, reps)
    base = rows["pid (baseline)"]["step_us"]
    print(f"{'controller':<30}{'step [us]':>12}{'in-loop [us]':>15}{'step / pid':>12}")
    for label, r in rows.items():
        comp = f"{r['in_loop_us']:.3f}" if "in_loop_us" in r else "-"
        print(f"{label:<30}{r['step_us']:>12.2f}{comp:>15}{r['step_us'] / base:>12.2f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
