"""Wall time of a 24 s SCORBOT run at 1 kHz under a PD controller with the full actuator
model (voltage-commanded DC motors, gears, friction, encoders), as a real-time factor,
beside the same loop written directly over MuJoCo's ``mj_step`` in the same process.

    python benchmarks/bench_simulation.py [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import tempfile
import time

import numpy as np

import armbench as ab
from armbench.controllers.pd import PD
from armbench.trajectory import Sinusoid

DURATION = 24.0


def scenario() -> ab.Scenario:
    robot = ab.robots.load("scorbot-er-v-plus")
    ref = Sinusoid(amplitude=[0.8, 0.3, 0.4], omega=[0.5, 0.7, 0.9], offset=[0.0, 0.6, 0.8])
    return ab.Scenario(
        robot=robot,
        controller=PD(Kp=[300.0, 400.0, 300.0], Kv=[5.0, 8.0, 5.0], output_kind="voltage"),
        reference=ref,
        duration=DURATION,
        events=(ab.TorqueStep(t=13.0, joint=2, torque=2.0),),
    )


def run_armbench(sc: ab.Scenario) -> float:
    t0 = time.perf_counter()
    ab.simulate(sc)
    return time.perf_counter() - t0


def run_mujoco(sc: ab.Scenario) -> float | None:
    """The same arm exported to URDF, loaded in MuJoCo (RK4, 1 ms), a Python PD torque
    loop calling mj_step each millisecond (no motor model: MuJoCo's armature and damping
    stand for the reflected rotor inertia and back-EMF)."""
    try:
        import mujoco
    except ImportError:
        return None
    robot = sc.robot
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "scorbot.urdf")
        robot.to_urdf(path)
        m = mujoco.MjModel.from_xml_path(path)
    m.opt.timestep = 1e-3
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.dof_armature[:] = robot.reflected_inertia
    m.dof_damping[:] = [
        a.emf_damping + a.reflected_damping + lk.Fv
        for a, lk in zip(robot.actuators, robot.links, strict=True)
    ]
    data = mujoco.MjData(m)
    K = int(round(sc.duration / 1e-3))
    rq, rqd, _ = sc.reference.evaluate(np.arange(K + 1) * 1e-3)
    data.qpos[:] = rq[0]
    Kp = np.array([300.0, 400.0, 300.0]) * np.array([a.torque_per_volt for a in robot.actuators])
    Kv = np.array([5.0, 8.0, 5.0]) * np.array([a.torque_per_volt for a in robot.actuators])
    Q = np.empty((K + 1, 3))
    t0 = time.perf_counter()
    for k in range(K):
        q, qd = data.qpos, data.qvel
        data.ctrl[:] = 0.0
        data.qfrc_applied[:] = Kp * (rq[k] - q) + Kv * (rqd[k] - qd)
        mujoco.mj_step(m, data)
        Q[k + 1] = data.qpos
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--profile", action="store_true", help="print where the time goes")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    sc = scenario()
    short = sc.replace(duration=0.05, events=())
    ab.simulate(short)  # compile / load the numba kernels
    ours = min(run_armbench(sc) for _ in range(args.repeat))
    pin_sc = sc.replace(plant=ab.PlantOptions(engine="pinocchio"), duration=4.0, events=())
    pin_engine = run_armbench(pin_sc) * (DURATION / 4.0)
    mj = run_mujoco(sc)
    mj = None if mj is None else min([mj] + [run_mujoco(sc) for _ in range(args.repeat - 1)])
    print(
        f"SCORBOT-ER V plus, {DURATION:g} s at 1 kHz, PD (voltage), "
        "DC motors + gears + friction + encoders"
    )
    print(f"{'loop':44s} {'wall [s]':>9s} {'real-time x':>12s}")
    print(f"{'armbench (numba engine)':44s} {ours:9.3f} {DURATION / ours:12.1f}")
    print(
        f"{'armbench (pinocchio engine, 4 s, scaled)':44s} {pin_engine:9.3f} "
        f"{DURATION / pin_engine:12.1f}"
    )
    if mj is not None:
        print(f"{'MuJoCo mj_step loop, Python PD (no motors)':44s} {mj:9.3f} {DURATION / mj:12.1f}")
        print(f"ratio armbench / MuJoCo wall time: {ours / mj:.2f}")
    print(f"target: 50x real time (24 s in < 0.5 s): {'met' if ours < 0.5 else 'NOT met'}")
    if args.profile:
        pr = cProfile.Profile()
        pr.enable()
        ab.simulate(sc)
        pr.disable()
        s = io.StringIO()
        pstats.Stats(pr, stream=s).sort_stats("tottime").print_stats(8)
        print(s.getvalue())


if __name__ == "__main__":
    main()
