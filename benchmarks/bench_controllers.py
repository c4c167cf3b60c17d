"""Microseconds per controller step, every joint-space / Cartesian controller, on the
SCORBOT-ER V plus (3 DOF) and the PUMA 560 (6 DOF), beside one raw ``pinocchio.rnea`` call
in the same process (the yardstick: a controller step can hardly cost less than one
inverse-dynamics pass when it uses the model).

Run:  .venv/bin/python benchmarks/bench_controllers.py [--reps 20000] [--json out.json]

Each figure is the best of 5 ``timeit`` repetitions of ``step(state, t, y, r)`` with a
realistic measurement and reference (a configuration inside the joint limits, non-zero
velocities and accelerations); the first steps (state set-up, the compilation of the
numba kernels) are excluded. The ratio to the raw RNEA call makes figures from machines
under different load comparable. Goal: under 20 us per step on 3 DOF.
"""

from __future__ import annotations

import argparse
import json
import timeit
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from armbench.control import Measurement, Reference, SimContext
from armbench.control.adaptive import AdaptiveComputedTorque
from armbench.control.bangbang import BangBang
from armbench.control.cartesian import CartesianPD, ResolvedRate
from armbench.control.computed_torque import ComputedTorque
from armbench.control.independent_joint import IndependentJoint
from armbench.control.pd import PD
from armbench.control.pid import PID
from armbench.control.pid_gravity import PIDGravity
from armbench.control.slotine_li import SlotineLi
from armbench.model import robots
from armbench.motion import trajectory as tr

Builder = Callable[[Any], Any]

CONTROLLERS: dict[str, Builder] = {
    "pd": lambda m: PD(Kp=100.0, Kd=10.0),
    "bang-bang": lambda m: BangBang(u_max=1.0, deadband=0.01, hysteresis=0.005),
    "pid (parallel, filter, AW)": lambda m: PID(
        Kp=100.0, Ki=50.0, Kd=5.0, Tf=0.005, KT=10.0, model=m
    ),
    "pid (Eq. 11 velocity, AW)": lambda m: PID(
        Kp=100.0, Ki=50.0, Kd=5.0, KT=2.0, form="velocity", model=m
    ),
    "pid-gravity": lambda m: PIDGravity(m, Kp=100.0, Kd=10.0, Ki=20.0),
    "independent-joint": lambda m: IndependentJoint(m, wn=20.0, zeta=1.0),
    "computed-torque (PD)": lambda m: ComputedTorque.critical(m, 100.0),
    "computed-torque (PID)": lambda m: ComputedTorque(m, Kp=100.0, Kd=20.0, Ki=500.0),
    "adaptive-ct (links)": lambda m: AdaptiveComputedTorque(m, Kp=100.0, Kd=20.0, Gamma=100.0),
    "adaptive-ct (full)": lambda m: AdaptiveComputedTorque(
        m, Kp=100.0, Kd=20.0, Gamma=1.0, parameters="full"
    ),
    "slotine-li (links)": lambda m: SlotineLi(m, Lambda=10.0, K=20.0, Gamma=5.0),
    "slotine-li (full)": lambda m: SlotineLi(m, Lambda=10.0, K=20.0, Gamma=1.0, parameters="full"),
    "cartesian-pd": lambda m: CartesianPD(m, Kp=400.0, Kd=40.0, Kq=1.0),
    "resolved-rate": lambda m: ResolvedRate(m, Kx=10.0, Kd=20.0, Kq=100.0),
}


def setup(robot: Any, K: int = 4096) -> tuple[SimContext, Measurement, Reference]:
    n = robot.n
    lo = np.maximum(robot.q_min, -2.0)
    hi = np.minimum(robot.q_max, 2.0)
    mid = 0.5 * (lo + hi)
    ref = tr.Sinusoid(amplitude=0.2 * (hi - lo) / 2, omega=np.linspace(1.0, 2.0, n), offset=mid)
    t = np.arange(K) * 1e-3
    rq, rqd, rqdd = ref.evaluate(t)
    ctx = SimContext(
        n=n, Ts=1e-3, q0=rq[0].copy(), qd0=rqd[0].copy(), t=t, ref_q=rq, ref_qd=rqd, ref_qdd=rqdd
    )
    k = 100
    y = Measurement(q=rq[k] + 0.01, qd=rqd[k] - 0.05, qdd=rqdd[k] + 0.1)
    r = Reference(q=rq[k], qd=rqd[k], qdd=rqdd[k], k=k)
    return ctx, y, r


def bench_one(ctrl: Any, ctx: SimContext, y: Measurement, r: Reference, reps: int) -> float:
    state = ctrl.init_state(ctx)
    if getattr(state, "log", None) is not None:  # adaptive laws: do not run off the log
        state.log = None
    for _ in range(10):
        ctrl.step(state, 0.1, y, r)
    t = timeit.repeat(lambda: ctrl.step(state, 0.1, y, r), number=reps, repeat=5)
    return min(t) / reps * 1e6


def bench_rnea(robot: Any, y: Measurement, reps: int) -> float:
    model, data = robot.model, robot.model.createData()
    q, qd, qdd = y.q.copy(), y.qd.copy(), y.qdd.copy()
    t = timeit.repeat(lambda: pin.rnea(model, data, q, qd, qdd), number=reps, repeat=5)
    return min(t) / reps * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=20000)
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args()
    arms = ["scorbot-er-v-plus"] + (["puma560"] if "puma560" in robots.names() else [])
    table: dict[str, dict[str, float]] = {}
    for name in arms:
        robot = robots.load(name)
        ctx, y, r = setup(robot)
        col = {"pinocchio.rnea (raw)": bench_rnea(robot, y, args.reps)}
        for label, build in CONTROLLERS.items():
            col[label] = bench_one(build(robot), ctx, y, r, args.reps)
        table[f"{name} ({robot.n} DOF)"] = col
    heads = list(table)
    print(f"{'us per step (x one rnea)':<30}" + "".join(f"{h:>30}" for h in heads))
    for label in next(iter(table.values())):
        cells = "".join(
            f"{table[h][label]:>21.2f} ({table[h][label] / table[h]['pinocchio.rnea (raw)']:4.1f}x)"
            for h in heads
        )
        print(f"{label:<30}{cells}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(table, f, indent=2)


if __name__ == "__main__":
    main()
