"""Force and interaction control: the per-step cost of each law, and what contact costs
the loop.

    .venv/bin/python benchmarks/bench_force.py [--rounds 7] [--json out.json]

1. Each force law of :mod:`armbench.control.force` (force-spring, hybrid position/force,
   impedance, pure impedance with the inner position loop, adaptive impedance) on the
   3-DOF SCORBOT-ER V plus model: the time of one ``step`` (Python entry and its compiled
   core: task kinematics, gravity, M(q) where the law needs it, inverse kinematics), the
   median over the rounds of a block of 3000 calls. Budget: 20 us per step.
2. The loop with contact: the SCORBOT pushing a wall (tool kinematics, the contact law and
   J^T F in every RK4 stage, the force sensor every sample) under armbench's compiled PD,
   against the same run with no environment (the free-motion path), as us per sample and
   their ratio.

Timing: CPU time (``time.process_time``), compilation excluded (a warm-up first), cases
interleaved within each round, the median of the rounds.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

import numpy as np

import armbench as ab
from armbench.control import Measurement, Reference, SimContext, get
from armbench.model import robots
from armbench.motion import trajectory as tr
from armbench.sim.environment import Environment

BUDGET_US = 20.0
ARM = robots.load("scorbot-er-v-plus")
Q0 = np.array([0.1, 0.5, -0.4])

LAWS = {
    "force-spring": lambda: get("force-spring")(model=ARM, direction=(0, 0, -1), f_d=5.0),
    "hybrid-force-position": lambda: get("hybrid-force-position")(
        model=ARM, C=(1, 1, 0), f_d=(0, 0, 5.0)
    ),
    "impedance": lambda: get("impedance")(model=ARM),
    "impedance-position": lambda: get("impedance-position")(model=ARM, f_d=(0, 0, 5.0)),
    "adaptive-impedance": lambda: get("adaptive-impedance")(
        model=ARM, f_d=(0, 0, 5.0), force_axis=2
    ),
}


def _step_timer(name: str, calls: int = 3000) -> Any:
    c = LAWS[name]()
    n = ARM.n
    z = np.zeros((4, n))
    ctx = SimContext(n=n, Ts=c.Ts, q0=Q0, qd0=z[0], t=np.arange(4) * c.Ts,
                     ref_q=np.tile(Q0, (4, 1)), ref_qd=z, ref_qdd=z)  # fmt: skip
    st = c.init_state(ctx)
    y = Measurement(q=Q0 + 0.01, qd=np.full(n, 0.1), qdd=np.zeros(n), F=np.array([0, 0, -3.0]))
    r = Reference(q=Q0.copy(), qd=np.zeros(n), qdd=np.zeros(n))
    for _ in range(50):
        c.step(st, 0.0, y, r)

    def run() -> float:
        t0 = time.process_time()
        for i in range(calls):
            c.step(st, i * 1e-3, y, r)
        return (time.process_time() - t0) / calls * 1e6

    return run


def _contact_scenario(with_env: bool) -> ab.Scenario:
    # the tool (at q0) pushed 5 mm into a floor under it by a stiff joint PD
    x0 = ARM.fk(Q0)[:3, 3]
    env = Environment(point=x0 - np.array([0, 0, 0.002]), normal=(0, 0, 1), ke=2e4, be=50.0)
    q_push = ARM.ik(x0 - np.array([0, 0, 0.007]), q0=Q0)
    pd = get("pid-gravity")(ARM, Kp=2000.0, Kd=40.0, Ki=0.0)
    return ab.Scenario(robot=ARM, controller=pd, reference=tr.Constant(q_push), duration=10.0,
                       q0=Q0, environment=env if with_env else None)  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args()

    timers = {name: _step_timer(name) for name in LAWS}
    per: dict[str, list[float]] = {name: [] for name in LAWS}
    scs = {"free": _contact_scenario(False), "contact": _contact_scenario(True)}
    for sc in scs.values():
        ab.simulate(sc)  # compile
    loop: dict[str, list[float]] = {k: [] for k in scs}
    for _ in range(args.rounds):
        for name, run in timers.items():
            per[name].append(run())
        for k, sc in scs.items():
            t0 = time.process_time()
            ab.simulate(sc)
            loop[k].append((time.process_time() - t0) / sc.n_samples * 1e6)
    res_c = ab.simulate(scs["contact"])
    out: dict[str, Any] = {"budget_us": BUDGET_US, "step_us": {}, "loop_us_per_sample": {}}
    print(f"force laws on the 3-DOF SCORBOT model, us per step (budget {BUDGET_US:g} us):")
    ok = True
    for name in LAWS:
        med = statistics.median(per[name])
        ok &= med <= BUDGET_US
        out["step_us"][name] = med
        print(f"  {name:24s} {med:7.2f} us  {'ok' if med <= BUDGET_US else 'OVER BUDGET'}")
    free, contact = (statistics.median(loop[k]) for k in ("free", "contact"))
    out["loop_us_per_sample"] = {"free": free, "contact": contact, "ratio": contact / free}
    f = -res_c.contact["F"][-1]
    print(f"loop, SCORBOT compiled PID+g, 10 s at 1 kHz: free {free:.2f} us/sample, "
          f"pushing a wall {contact:.2f} us/sample ({contact / free:.2f}x); "
          f"steady push {np.linalg.norm(f):.2f} N")  # fmt: skip
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
