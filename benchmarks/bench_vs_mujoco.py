"""armbench against MuJoCo, like for like: the SCORBOT-ER V plus, 24 s at 1 kHz, torque PD.

    .venv/bin/python benchmarks/bench_vs_mujoco.py [--rounds 7] [--duration 24] [--json out.json]

Both sides simulate the same thing:

* the same arm: ``robots.load("scorbot-er-v-plus")`` with its joint friction removed (MuJoCo
  would model URDF friction as a friction-loss constraint, armbench as a smooth law: not
  the same physics), exported with ``armbench.robots.to_urdf`` and loaded by MuJoCo;
* the same rotor terms: armbench's plant adds the reflected rotor inertia N^2 Jm as
  armature and the rotor damping N^2 Bm; MuJoCo gets them as ``dof_armature`` and
  ``dof_damping``;
* the same integrator: classical RK4, one 1 ms step per sample, the torque held over the
  step (MuJoCo's ``mjINT_RK4``; contacts, joint limits and friction loss disabled, gravity
  set to the robot's ``gravity_acc``);
* the same controller: ``tau = Kp (q_ref - q) + Kd (qd_ref - qd)`` from the exact state
  at each sample (armbench: :class:`armbench.control.pd.PD` with ideal sensors, whose
  torque command goes through an ideal current loop; MuJoCo: the same law in Python
  each step, written into ``qfrc_applied``), the reference being the SCORBOT study's path;
* the same start (off the reference, at rest) and the same event (a 2 N m elbow torque
  step at 13 s, as in the study), added to ``qfrc_applied`` on the MuJoCo side.

The gate: the two joint trajectories agree to 1e-9 rad (printed; exit status 1 if not)
and the current loop never saturates (else armbench would not be applying the PD torque).
Timing: CPU time (``time.process_time``) of a whole run on each side, reference
evaluation and logging included, numba compilation excluded (a warm-up run first);
rounds interleaved (armbench, MuJoCo, armbench, ...) so that drifts in clock speed and
load hit both alike; the median of the rounds, and the median of the per-round ratios.
The issue's target: armbench at least 2x faster.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from typing import Any

import numpy as np

import armbench as ab
from armbench.control.pd import PD
from armbench.model.robot import Robot

ARM = "scorbot-er-v-plus"
KP = np.array([300.0, 300.0, 300.0])  # [N m/rad]
KD = np.array([20.0, 20.0, 20.0])  # [N m s/rad]
Q0_OFFSET = np.array([0.02, -0.02, 0.03])  # start off the reference [rad], at rest
STEP_T, STEP_JOINT, STEP_TAU = 13.0, 2, 2.0  # the study's elbow step
TOLERANCE = 1e-9  # [rad]


def frictionless(robot: Robot) -> Robot:
    """``robot`` with Fv = Fc = 0 on every joint (motors, gears and rotor terms kept)."""
    links = [dataclasses.replace(lk, Fv=0.0, Fc_pos=0.0, Fc_neg=0.0) for lk in robot.links]
    return Robot(
        f"{robot.name} (no joint friction)",
        links,
        gravity=robot.gravity_acc,
        tool=robot.tool,
        base=robot.base,
        coulomb_velocity=robot.coulomb_velocity,
    )


def pd(Kp: np.ndarray, Kd: np.ndarray) -> PD:
    """armbench's PD (torque output), whichever name its derivative gain has (Kd or Kv)."""
    names = {f.name for f in dataclasses.fields(PD)}
    return PD(Kp=Kp, **({"Kd": Kd} if "Kd" in names else {"Kv": Kd}))


def scenario(duration: float = 24.0, step_t: float | None = STEP_T) -> ab.Scenario:
    """The armbench side. ``step_t``: time of the elbow torque step (None: no event)."""
    from armbench.studies.scorbot_path import joint_reference

    robot = frictionless(ab.robots.load(ARM))
    ref = joint_reference()
    q0 = ref.evaluate(np.array([0.0]))[0][0] + Q0_OFFSET
    events = () if step_t is None else (ab.TorqueStep(t=step_t, joint=STEP_JOINT, torque=STEP_TAU),)
    return ab.Scenario(
        robot=robot,
        controller=pd(KP, KD),
        reference=ref,
        duration=duration,
        sensors=ab.Sensors.ideal(),
        events=events,
        q0=q0,
        qd0=np.zeros(robot.n),
        name="like for like with MuJoCo",
    )


def mujoco_model(robot: Robot) -> Any:
    """The arm in MuJoCo: ``robots.to_urdf``, RK4 at 1 ms, the rotor terms as armature and damping,
    no contacts, joint limits or friction loss, the robot's gravity."""
    import mujoco

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "arm.urdf")
        ab.robots.to_urdf(robot, path)
        m = mujoco.MjModel.from_xml_path(path)
    if m.nv != robot.n:
        raise RuntimeError(f"MuJoCo model has {m.nv} dofs, the robot {robot.n}")
    m.opt.timestep = 1e-3
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    m.opt.gravity[:] = robot.gravity_acc
    m.dof_armature[:] = robot.reflected_inertia
    m.dof_damping[:] = [0.0 if a is None else a.reflected_damping for a in robot.actuators]
    m.dof_frictionloss[:] = 0.0
    off = mujoco.mjtDisableBit
    m.opt.disableflags |= off.mjDSBL_CONTACT | off.mjDSBL_LIMIT | off.mjDSBL_FRICTIONLOSS
    return m


def run_mujoco(m: Any, sc: ab.Scenario, Kp: np.ndarray = KP, Kd: np.ndarray = KD) -> np.ndarray:
    """The scenario on MuJoCo with the PD in Python; returns q at every sample (K + 1, n).
    The reference is evaluated and the events tabulated inside (as ``simulate`` does)."""
    import mujoco

    if abs(m.opt.timestep - sc.Ts) > 1e-15:
        raise ValueError(f"MuJoCo timestep {m.opt.timestep} != scenario Ts {sc.Ts}")
    K, n = sc.n_samples, sc.robot.n
    t = np.arange(K + 1) * sc.Ts
    rq, rqd, _ = sc.reference.evaluate(t)
    text = np.zeros((K + 1, n))
    for ev in sc.events:
        text[:, ev.joint] += ev.profile(t)
    d = mujoco.MjData(m)
    d.qpos[:] = sc.q0
    d.qvel[:] = sc.qd0
    Q = np.empty((K + 1, n))
    Q[0] = d.qpos
    qpos, qvel, qfrc = d.qpos, d.qvel, d.qfrc_applied  # views, valid for d's lifetime
    step = mujoco.mj_step
    for k in range(K):
        qfrc[:] = Kp * (rq[k] - qpos) + Kd * (rqd[k] - qvel) + text[k]
        step(m, d)
        Q[k + 1] = qpos
    return Q


def run_mujoco_steps_only(m: Any, K: int, q0: np.ndarray) -> None:
    """K bare ``mj_step`` calls (no controller): MuJoCo's own share of ``run_mujoco``."""
    import mujoco

    d = mujoco.MjData(m)
    d.qpos[:] = q0
    step = mujoco.mj_step
    for _ in range(K):
        step(m, d)


def cpu(fn: Any, *args: Any) -> tuple[float, Any]:
    t0 = time.process_time()
    out = fn(*args)
    return time.process_time() - t0, out


def machine() -> dict[str, Any]:
    import mujoco
    import numba

    cpu_name = platform.processor()
    try:
        with open("/proc/cpuinfo") as f:
            cpu_name = next(ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return {
        "cpu": cpu_name,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "mujoco": mujoco.__version__,
        "armbench": ab.__version__,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds (median kept)")
    ap.add_argument("--duration", type=float, default=24.0, help="simulated seconds")
    ap.add_argument("--json", type=str, default=None, help="write the figures here")
    args = ap.parse_args(argv)
    if args.rounds < 5:
        ap.error("--rounds must be at least 5 (the median of 5 or more)")
    try:
        import mujoco  # noqa: F401
    except ImportError:
        print("mujoco is not installed (pip install mujoco): nothing to compare against")
        return 1
    sc = scenario(args.duration, STEP_T if args.duration > STEP_T else None)
    m = mujoco_model(sc.robot)
    K = sc.n_samples
    ab.simulate(sc.replace(duration=0.05, events=()))  # compile / load the numba kernels
    run_mujoco(m, sc.replace(duration=0.05, events=()))

    t_ab, t_mj, t_bare = [], [], []
    res = q_mj = None
    for _ in range(args.rounds):
        dt, res = cpu(ab.simulate, sc)
        t_ab.append(dt)
        dt, q_mj = cpu(run_mujoco, m, sc)
        t_mj.append(dt)
        dt, _ = cpu(run_mujoco_steps_only, m, K, sc.q0)
        t_bare.append(dt)
    assert res is not None and q_mj is not None
    diff = np.abs(res.q - q_mj).max(axis=0)
    saturated = bool(res.saturated.any())
    agree = bool(diff.max() <= TOLERANCE) and not saturated
    med_ab, med_mj, med_bare = (statistics.median(v) for v in (t_ab, t_mj, t_bare))
    ratio = med_mj / med_ab
    ratio_rounds = statistics.median(b / a for a, b in zip(t_ab, t_mj, strict=True))

    print(
        f"{ARM}, {args.duration:g} s at 1 kHz ({K} samples), torque PD, rotor terms, ideal "
        f"sensors, no joint friction; CPU time, median of {args.rounds} interleaved rounds"
    )
    print(f"  {'loop':46s} {'CPU [s]':>8s} {'us/sample':>10s} {'real-time x':>12s}")
    rows = [
        ("armbench simulate (whole run)", med_ab),
        ("MuJoCo mj_step RK4 + PD in Python", med_mj),
        ("MuJoCo mj_step alone (no controller, info)", med_bare),
    ]
    for label, v in rows:
        print(f"  {label:46s} {v:8.3f} {v / K * 1e6:10.2f} {args.duration / v:12.1f}")
    print(
        f"  speed-up armbench over MuJoCo: {ratio:.2f}x (median of per-round ratios "
        f"{ratio_rounds:.2f}x); target >= 2x: {'met' if ratio >= 2.0 else 'NOT met'}"
    )
    print(
        "  max |q_armbench - q_mujoco| per joint [rad]: "
        + ", ".join(f"{v:.2e}" for v in diff)
        + f" (gate {TOLERANCE:g}: {'pass' if diff.max() <= TOLERANCE else 'FAIL'}); "
        f"current loop saturated: {saturated}"
    )
    if args.json:
        out = {
            "benchmark": "vs_mujoco",
            "command": " ".join([os.path.basename(sys.executable), *sys.argv]),
            "machine": machine(),
            "duration_s": args.duration,
            "samples": K,
            "rounds": args.rounds,
            "cpu_s": {"armbench": t_ab, "mujoco": t_mj, "mujoco_mj_step_only": t_bare},
            "median_cpu_s": {"armbench": med_ab, "mujoco": med_mj, "mujoco_mj_step_only": med_bare},
            "speedup": ratio,
            "speedup_median_of_rounds": ratio_rounds,
            "target_speedup": 2.0,
            "max_abs_q_diff_rad": diff.tolist(),
            "tolerance_rad": TOLERANCE,
            "saturated": saturated,
            "agree": agree,
        }
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    return 0 if agree else 1


if __name__ == "__main__":
    raise SystemExit(main())
