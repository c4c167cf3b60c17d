"""Every registered controller: compiled or not (and why not), the cost of its step, and
the cost of a closed-loop sample with it, on the SCORBOT-ER V plus (3 DOF) and the PUMA 560
(6 DOF); the force laws on the 2-DOF Cartesian arm against a wall.

Run:  .venv/bin/python benchmarks/bench_controllers.py [--json out.json] [--markdown]

Three figures per law and arm, each the best of 5 repetitions after a warm-up (the
compilation of the numba kernels excluded):

* ``kernel``: microseconds per call of the law's compiled kernel, called from compiled
  code as the loop calls it (a compiled harness calls it ``reps`` times on a realistic
  measurement and reference); "-" for a law on the Python path.
* ``step``: microseconds per call of the Python ``step(state, t, y, r)``, for every law
  (for a compiled law the kernel plus the Python call and the copy into its records).
* ``run x PD``: the closed loop's cost per sample (``armbench.sim.loop.run`` over a 2 s
  run: plant, sensors, logging and the controller, compiled where the law is) divided by
  the same run under a compiled PD with the same output kind (on the contact scenario:
  the same contact run under a PD), in this process: a ratio that holds across machines.

Gates (exit 1 when one fails): every law but MPC compiled; computed torque through the
voltage drive <= 1.5x a compiled voltage PD per sample on the SCORBOT; the hybrid force
law <= 1.5x a compiled PD on the contact scenario of examples/hybrid-force-cartesian.toml;
the rule-based supervisor's kernel <= 10 us per step. ``--markdown`` prints the table of
docs/controllers.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import timeit
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import armbench as ab
from armbench.control import Measurement, Reference, SimContext, get, names
from armbench.control.kernel import MEASUREMENT, reference_table
from armbench.io.scenarios import load_file
from armbench.model import robots
from armbench.motion import trajectory as tr
from armbench.sim import loop
from armbench.sim.simulate import _start
from armbench.util.errors import ValidationError
from armbench.util.jit import bind

ROOT = Path(__file__).resolve().parent.parent
Builder = Callable[[Any], Any]
PD = get("pd")
CT = get("computed-torque")
MRAC = get("mrac")

# gains that make each law run on the arms (torque-level unless the law is a voltage one)
BUILD: dict[str, Builder] = {
    "pd": lambda m: PD(Kp=100.0, Kd=10.0),
    "bang-bang": lambda m: get("bang-bang")(u_max=1.0, deadband=0.01, hysteresis=0.005),
    "pid": lambda m: get("pid")(Kp=100.0, Ki=50.0, Kd=5.0, Tf=0.005, KT=10.0, model=m),
    "pid-gravity": lambda m: get("pid-gravity")(m, Kp=100.0, Kd=10.0, Ki=20.0),
    "independent-joint": lambda m: get("independent-joint")(m, wn=20.0, zeta=1.0),
    "computed-torque": lambda m: CT(m, Kp=100.0, Kd=20.0, Ki=500.0),
    "adaptive-computed-torque": lambda m: get("adaptive-computed-torque")(
        m, Kp=100.0, Kd=20.0, Gamma=100.0
    ),
    "slotine-li": lambda m: get("slotine-li")(m, Lambda=10.0, K=20.0, Gamma=5.0),
    "cartesian-pd": lambda m: get("cartesian-pd")(m, Kp=400.0, Kd=40.0, Kq=1.0),
    "resolved-rate": lambda m: get("resolved-rate")(m, Kx=10.0, Kd=20.0, Kq=100.0),
    "fuzzy": lambda m: get("fuzzy")(model=m),
    "mpc-g": lambda m: get("mpc-g")(model=m, N2=10, Nu=3),
    "mrac": lambda m: MRAC(subsystem=1, model=m),
    "rule-based-supervisor": lambda m: get("rule-based-supervisor")(
        robust=MRAC(subsystem=1, model=m), default=MRAC(subsystem=2, model=m)
    ),
    "voltage-drive": lambda m: get("voltage-drive")(inner=CT(m, Kp=100.0, Kd=20.0), model=m),
    "two-level": lambda m: get("two-level")(servo=PD(Kp=100.0, Kd=10.0), increments=32),
}
# the force laws: built from the contact scenario's own law where it is that one
FORCE = {
    "force-spring", "hybrid-force-position", "impedance", "impedance-position",
    "adaptive-impedance",
}  # fmt: skip
WHY_NOT = {"mpc-g": "its step is an OSQP solve (the library call is the point)"}


def _time_kernel(p, m, k, t, Ts, y, F, ref, u, reps):  # pragma: no cover - numba (bind)
    for _ in range(reps):
        fn(p, m, k, t, Ts, y, F, ref, u)  # noqa: F821 - bound


def setup(robot: Any, K: int = 4096) -> tuple[SimContext, Measurement, Reference]:
    n = robot.n
    lo, hi = np.maximum(robot.q_min, -2.0), np.minimum(robot.q_max, 2.0)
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


def kernel_us(ctrl: Any, ctx: SimContext, y: Measurement, r: Reference, reps: int) -> float | None:
    state = ctrl.init_state(ctx)
    cs = ctrl.compiled_step(state)
    if cs is None:
        return None
    yk = np.zeros(ctx.n, MEASUREMENT)
    yk["q"], yk["qd"], yk["qdd"] = y.q, y.qd, y.qdd
    table = reference_table(ctx.ref_q, ctx.ref_qd, ctx.ref_qdd)
    window = table[r.k :]
    harness = bind(_time_kernel, fn=cs.fn)
    u = np.zeros(ctx.n)
    args = (cs.params, cs.state, r.k, 0.1, ctrl.Ts, yk, np.asarray(y.F, float), window, u)
    harness(*args, 10)
    best = min(timeit.repeat(lambda: harness(*args, reps), number=1, repeat=5))
    return best / reps * 1e6


def step_us(ctrl: Any, ctx: SimContext, y: Measurement, r: Reference, reps: int) -> float:
    state = ctrl.init_state(ctx)
    for _ in range(10):
        ctrl.step(state, 0.1, y, r)
    return (
        min(timeit.repeat(lambda: ctrl.step(state, 0.1, y, r), number=reps, repeat=5)) / reps * 1e6
    )


def run_s(sc: Any) -> float:
    """Seconds of ``loop.run`` over the whole scenario, best of 5 (set-up excluded)."""
    best = np.inf
    for _ in range(6):
        model, data, state = _start(sc)
        t0 = time.perf_counter()
        loop.run(model, data, sc.controller, state, model.K + 1)
        best = min(best, time.perf_counter() - t0)
    return float(best)


def scenario(robot: Any, ctrl: Any, duration: float = 2.0) -> Any:
    lo, hi = np.maximum(robot.q_min, -2.0), np.minimum(robot.q_max, 2.0)
    q0 = 0.5 * (lo + hi)
    ref = tr.Quintic(q0, q0 + 0.2 * (hi - lo) / 2, duration / 2)
    return ab.Scenario(robot=robot, controller=ctrl, reference=ref, duration=duration)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=20000)
    ap.add_argument("--json", type=str, default=None)
    ap.add_argument("--markdown", action="store_true", help="print the docs table")
    args = ap.parse_args()
    table: dict[str, dict[str, dict[str, Any]]] = {}
    pd_run: dict[tuple[str, str], float] = {}
    for arm_name in ("scorbot-er-v-plus", "puma560"):
        robot = robots.load(arm_name)
        ctx, y, r = setup(robot)
        for kind in ("torque", "voltage"):
            if kind == "voltage" and not robot.has_motors:
                continue
            pd = PD(Kp=5.0 if kind == "voltage" else 100.0, Kd=0.5 if kind == "voltage" else 10.0,
                    output_kind=kind)  # fmt: skip
            pd_run[(arm_name, kind)] = run_s(scenario(robot, pd))
        for cname in sorted(set(names()) - FORCE):
            try:
                ctrl = BUILD[cname](robot)
                ctrl.check(robot.n)
            except ValidationError as exc:
                table.setdefault(cname, {})[arm_name] = {"refuses": str(exc)}
                continue
            ks = kernel_us(ctrl, ctx, y, r, args.reps)
            cell: dict[str, Any] = {
                "compiled": ks is not None,
                "kernel_us": ks,
                "step_us": step_us(ctrl, ctx, y, r, max(200, args.reps // 20)),
            }
            try:
                cell["run_x_pd"] = run_s(scenario(robot, ctrl)) / pd_run[(arm_name, ctrl.output)]
            except ab.errors.ArmbenchError as exc:  # a law these gains cannot hold on the arm
                cell["run_x_pd"] = None
                cell["run_error"] = str(exc)[:120]
            table.setdefault(cname, {})[arm_name] = cell
    # the force laws, on the contact scenario
    base = load_file(ROOT / "examples" / "hybrid-force-cartesian.toml").scenarios[0]
    arm = base.robot
    ctx, y, r = setup(arm)
    pd_contact = run_s(base.replace(controller=PD(Kp=400.0, Kd=40.0)))
    for cname in sorted(FORCE):
        ctrl = base.controller if base.controller.name == cname else _force_law(cname, arm)
        ks = kernel_us(ctrl, ctx, y, r, args.reps)
        table.setdefault(cname, {})["cartesian-2 (contact)"] = {
            "compiled": ks is not None,
            "kernel_us": ks,
            "step_us": step_us(ctrl, ctx, y, r, max(200, args.reps // 20)),
            "run_x_pd": run_s(base.replace(controller=ctrl)) / pd_contact,
        }
    failures = gates(table)
    print_table(table, markdown=args.markdown)
    for f in failures:
        print("GATE FAILED:", f)
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=2))
    return 1 if failures else 0


def _force_law(cname: str, arm: Any) -> Any:
    """The other force laws on the contact scenario's wall (normal -y at y = 0.5 m)."""
    build = {
        "force-spring": lambda: get("force-spring")(
            model=arm, ke=1e4, Kp_f=100.0, Kd_f=20.0, f_d=10.0
        ),
        "impedance": lambda: get("impedance")(model=arm, Kp=2000.0, Kd=100.0),
        "impedance-position": lambda: get("impedance-position")(model=arm, f_d=10.0),
        "adaptive-impedance": lambda: get("adaptive-impedance")(model=arm, f_d=10.0, ke_hat=1e4),
    }
    return build[cname]()


def gates(table: dict[str, dict[str, dict[str, Any]]]) -> list[str]:
    out = []
    for cname, cols in table.items():
        for arm_name, c in cols.items():
            if "refuses" in c:
                continue
            if not c["compiled"] and cname not in WHY_NOT:
                out.append(f"{cname} on {arm_name} has no compiled step")
    vd = table["voltage-drive"]["scorbot-er-v-plus"]["run_x_pd"]
    if vd is None or vd > 1.5:
        out.append(f"computed torque through the voltage drive: {vd} x PD (> 1.5)")
    hy = table["hybrid-force-position"]["cartesian-2 (contact)"]["run_x_pd"]
    if hy > 1.5:
        out.append(f"hybrid force law: {hy:.2f} x PD on the contact scenario (> 1.5)")
    sup = table["rule-based-supervisor"]["scorbot-er-v-plus"]["kernel_us"]
    if sup is None or sup > 10.0:
        out.append(f"rule-based supervisor: {sup} us per step (> 10)")
    return out


def _fmt(v: Any, spec: str = ".2f", suffix: str = "") -> str:
    return "-" if v is None else f"{v:{spec}}{suffix}"


def print_table(table: dict[str, dict[str, dict[str, Any]]], markdown: bool) -> None:
    arms = ["scorbot-er-v-plus", "puma560", "cartesian-2 (contact)"]
    if markdown:
        print("| law | compiled | arm | kernel [us] | step [us] | run per sample, x PD |")
        print("| --- | --- | --- | ---: | ---: | ---: |")
    for cname in sorted(table):
        for arm_name in arms:
            c = table[cname].get(arm_name)
            if c is None:
                continue
            if "refuses" in c:
                comp, k, s, run = "refuses", "-", "-", c["refuses"][:60]
            else:
                comp = "yes" if c["compiled"] else f"no: {WHY_NOT.get(cname, 'NOT COMPILED')}"
                k, s = _fmt(c["kernel_us"]), _fmt(c["step_us"], ".1f")
                run = _fmt(c["run_x_pd"], ".2f", "x")
            if markdown:
                print(f"| `{cname}` | {comp} | {arm_name} | {k} | {s} | {run} |")
            else:
                print(f"{cname:26s} {arm_name:22s} {comp:10.10s} kernel {k:>8} us  "
                      f"step {s:>7} us  run {run:>7}")  # fmt: skip
    sys.stdout.flush()


if __name__ == "__main__":
    raise SystemExit(main())
