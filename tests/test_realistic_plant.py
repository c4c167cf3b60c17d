"""The realistic plant (two-inertia joints with backlash and compliance, Stribeck friction,
computation delay) against oracles that share no code with it: scipy's adaptive solve_ivp
on the two-inertia equations written out here (Pinocchio's ABA for the links), energy
conservation across the dead zone, the closed-form static deflection b + tau / K, and the
loop's own contracts (compiled and Python paths equal, the delay is one sample)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from armbench.model import terms
from armbench.model.actuators import Actuator, DCMotor
from armbench.model.robot import DH, Robot
from armbench.model.robots import scorbot as sb
from armbench.motion.trajectory import Sampled
from armbench.sim.loop import SimData, step
from armbench.sim.loop import build as build_model
from armbench.sim.plant import (
    DRIVE_CURRENT,
    DRIVE_VOLTAGE,
    OUTPUT,
    STATE,
    Drivetrain,
    PlantModel,
    PlantOptions,
    Workspace,
    initial_motor_state,
    plant_step,
)
from armbench.sim.sensors import Sensors
from armbench.sim.simulate import Scenario, simulate
from armbench.studies import scorbot_paper
from armbench.util.errors import ValidationError


def _run(pm: PlantModel, x: np.ndarray, u: np.ndarray, samples: int, substeps: int):
    W = Workspace(len(x))
    out = np.zeros(len(x), OUTPUT)
    tau_ext = np.zeros(len(x))
    for _ in range(samples):
        assert plant_step(pm.joints, pm.spec, x, u, tau_ext, out, substeps, W.work, W.scratch) == -1
    return x


def _state(q, qd, qm, qmd) -> np.ndarray:
    x = np.zeros(len(q), STATE)
    x["q"], x["qd"], x["qm"], x["qmd"] = q, qd, qm, qmd
    return x


def test_stribeck_friction_against_its_formula():
    """Armstrong-Helouvry's exponential Stribeck curve, written out, and the reduction to
    Coulomb + viscous friction when Fs = Fc."""
    qd = np.array([-0.3, -0.02, -1e-4, 0.0, 1e-4, 0.01, 0.02, 0.5])
    Fv, Fc, Fs, vs, vc = 0.025, 0.05, 0.08, 0.02, 1e-3
    got = terms.friction_stribeck(qd, Fv, Fc, Fc, Fs, Fs, 1 / vs, 1 / vc)
    want = Fv * qd + (Fc + (Fs - Fc) * np.exp(-((qd / vs) ** 2))) * np.tanh(qd / vc)
    np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-18)
    # at v_s the excess over Coulomb has decayed to 1/e
    at = terms.friction_stribeck(vs, 0.0, Fc, Fc, Fs, Fs, 1 / vs, 1 / vc)
    assert at == pytest.approx(Fc + (Fs - Fc) / math.e, rel=1e-9)
    np.testing.assert_allclose(
        terms.friction_stribeck(qd, Fv, Fc, 0.7 * Fc, Fc, 0.7 * Fc, 1 / vs, 1 / vc),
        terms.friction(qd, Fv, Fc, 0.7 * Fc, 1 / vc),
        rtol=1e-14,
    )


def test_backlash_torque_dead_zone():
    b, K, D = 1e-3, 400.0, 0.8
    assert terms.backlash_torque(0.9e-3, 5.0, K, D, b) == 0.0  # in the gap
    assert terms.backlash_torque(3e-3, 0.0, K, D, b) == pytest.approx(K * 2e-3)
    assert terms.backlash_torque(-3e-3, 0.1, K, D, b) == pytest.approx(-K * 2e-3 + D * 0.1)
    # separating fast: the damper would pull the teeth together; contact force is zero
    assert terms.backlash_torque(1.1e-3, -10.0, K, D, b) == 0.0


def _twin(robot: Robot, opts: PlantOptions, drive: int):
    """The two-inertia equations of plant.py's doc written out independently, with
    pinocchio.aba for the link side (no armature on compliant joints)."""
    model = robot.model.copy()
    data = model.createData()
    acts = robot.actuators
    N = np.array([a.ratio for a in acts])
    Kt = np.array([a.motor.Kt for a in acts])
    Ke = np.array([a.motor.Ke for a in acts])
    R = np.array([a.motor.R for a in acts])
    Bm = np.array([a.motor.Bm for a in acts])
    Vmax = np.array([a.motor.V_max for a in acts])
    Jr = N**2 * np.array([a.motor.Jm for a in acts])
    K = np.array([d.stiffness for d in opts.drivetrain])
    D = np.array([d.damping for d in opts.drivetrain])
    b = np.array([d.backlash for d in opts.drivetrain])
    ratio, vs = opts.stribeck
    Fv, Fc = np.array(robot.Fv), np.array(robot.Fc_pos)
    Fs = np.asarray(ratio) * Fc
    vc = robot.coulomb_velocity

    def f(t, x, u):
        n = robot.n
        q, qd, qm, qmd = x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :]
        if drive == DRIVE_VOLTAGE:
            i = (np.clip(u, -Vmax, Vmax) - Ke * N * qmd) / R
        else:
            i = u / (N * Kt)
        tm = N * Kt * i - N**2 * Bm * qmd
        dl, dd = qm - q, qmd - qd
        ts = np.where(dl > b, np.maximum(K * (dl - b) + D * dd, 0.0), 0.0)
        ts = np.where(dl < -b, np.minimum(K * (dl + b) + D * dd, 0.0), ts)
        fr = Fv * qd + (Fc + (Fs - Fc) * np.exp(-((qd / vs) ** 2))) * np.tanh(qd / vc)
        qdd = pin.aba(model, data, q, qd, ts - fr)
        return np.concatenate([qd, qdd, qmd, (tm - ts) / Jr])

    return f


@pytest.mark.parametrize("drive", [DRIVE_VOLTAGE, DRIVE_CURRENT])
def test_two_inertia_plant_matches_solve_ivp(drive):
    """0.25 s of the nominal realistic SCORBOT from rest, starting inside the gap (the
    links fall into contact under gravity) with a command that drives all three motors,
    against scipy's RK45 at rtol 1e-10 on the equations written out above."""
    robot, settings = sb.realistic_nominal()
    opts = PlantOptions(**settings)
    pm = PlantModel.build(robot, drive, replace_substeps(opts, 20), 1e-3)
    q0 = np.array([0.3, 0.5, 1.2])
    u = np.array([6.0, 3.0, -2.0]) if drive == DRIVE_VOLTAGE else np.array([0.5, 2.5, -1.0])
    x = _run(pm, _state(q0, np.zeros(3), q0, np.zeros(3)), u, 250, 20)
    f = _twin(robot, opts, drive)
    sol = solve_ivp(f, (0, 0.25), np.concatenate([q0, np.zeros(3), q0, np.zeros(3)]),
                    args=(u,), method="RK45", rtol=1e-10, atol=1e-12)  # fmt: skip
    ref = sol.y[:, -1]
    assert np.max(np.abs(ref[3:6])) > 0.1  # it moved
    # the dead zone's kinks make fixed-step RK4 low order at each crossing: the error
    # measured here falls from 5.7e-7 to 2e-8 rad going from 10 to 80 substeps (current
    # drive, the harder case: no back-EMF damping); a wrong term is off by far more
    np.testing.assert_allclose(x["q"], ref[:3], rtol=0, atol=1e-6)
    np.testing.assert_allclose(x["qm"], ref[6:9], rtol=0, atol=1e-6)
    np.testing.assert_allclose(x["qd"], ref[3:6], rtol=0, atol=5e-5)
    np.testing.assert_allclose(x["qmd"], ref[9:], rtol=0, atol=5e-5)


def replace_substeps(opts: PlantOptions, substeps: int) -> PlantOptions:
    return replace(opts, substeps=substeps)


def _turntable(Jm: float = 3e-6, N: float = 100.0) -> Robot:
    """One link turning about the vertical (gravity does no work), a lossless motor (no
    rotor friction), no joint friction."""
    motor = DCMotor(Kt=0.04, Ke=0.04, R=8.0, L=0.0, Jm=Jm, Bm=0.0, V_max=20.0, I_max=10.0)
    body = dict(
        name="link", mass=2.0, com=np.array([-0.1, 0.0, 0.0]), inertia=np.diag([1e-3, 0.02, 0.02]),
        q_min=-10.0, q_max=10.0, qd_max=50.0, tau_max=100.0, Fv=0.0, Fc_pos=0.0, Fc_neg=0.0,
        actuator=Actuator(motor, gear_ratio=N),
    )  # fmt: skip
    return Robot.from_dh("turntable", [DH(a=0.2, alpha=0.0, d=0.0)], [body])


def test_energy_is_conserved_across_the_dead_zone():
    """Lossless two-inertia joint (D = 0, no friction, zero motor current): the motor
    side, spun at 1 rad/s, crosses the gap, winds the spring, bounces, many times; the
    kinetic energy of both sides plus the spring's K dz^2 / 2 stays constant."""
    robot = _turntable()
    K, b = 50.0, 2e-3
    opts = PlantOptions(drivetrain=(Drivetrain(stiffness=K, damping=0.0, backlash=b),), substeps=10)
    pm = PlantModel.build(robot, DRIVE_CURRENT, opts, 1e-3)
    JL = float(pin.crba(robot.model, robot.model.createData(), np.zeros(1))[0, 0])
    Jr = robot.reflected_inertia[0]

    def energy(x):
        d = x["qm"][0] - x["q"][0]
        dz = d - b if d > b else (d + b if d < -b else 0.0)
        return 0.5 * JL * x["qd"][0] ** 2 + 0.5 * Jr * x["qmd"][0] ** 2 + 0.5 * K * dz**2

    x = _state([0.0], [0.0], [0.0], [1.0])
    e0 = energy(x)
    crossings, inside = 0, True
    for _ in range(40):
        _run(pm, x, np.zeros(1), 25, 10)
        d = abs(x["qm"][0] - x["q"][0])
        if (d <= b) != inside:
            crossings += 1
            inside = d <= b
        assert energy(x) == pytest.approx(e0, rel=2e-6)
    assert crossings >= 4  # it really went through the gap repeatedly


def test_static_deflection_is_backlash_plus_torque_over_stiffness():
    """A constant base voltage for 6 s: the base settles to a steady speed where neither
    side accelerates, so the transmission carries exactly the motor torque and
    qm - q = b sign(tau_m) + tau_m / K (closed form), tau_m = N Kt (V - Ke N qmd) / R -
    N^2 Bm qmd written out here, whatever the link's friction and the other joints do.
    (Shoulder and elbow are not checked: hanging under gravity they creep for tens of
    seconds through the regularised Coulomb friction, so they reach no exact rest.)"""
    robot, settings = sb.realistic_nominal()
    opts = PlantOptions(**settings)
    pm = PlantModel.build(robot, DRIVE_VOLTAGE, opts, 1e-3)
    q0 = np.array([0.2, 0.6, 1.1])
    u = np.array([1.0, 0.5, -0.5])
    x = _run(pm, _state(q0, np.zeros(3), q0, np.zeros(3)), u, 6000, 1)
    assert abs(x["qd"][0]) > 0.1  # the base turns
    a = robot.actuators[0]
    N, m = a.ratio, a.motor
    tm = N * m.Kt * (u[0] - m.Ke * N * x["qmd"][0]) / m.R - N**2 * m.Bm * x["qmd"][0]
    d = opts.drivetrain[0]
    want = math.copysign(d.backlash, tm) + tm / d.stiffness
    assert x["qm"][0] - x["q"][0] == pytest.approx(want, rel=1e-6)
    assert x["qmd"][0] == pytest.approx(x["qd"][0], rel=1e-5)  # the arm still settles


def test_initial_motor_state_is_at_rest_in_contact():
    """The run starts with the transmission carrying g(q0): the first accelerations of
    both sides vanish with the motor's holding current (current drive)."""
    robot, settings = sb.realistic_nominal()
    opts = PlantOptions(**settings)
    pm = PlantModel.build(robot, DRIVE_CURRENT, opts, 1e-3)
    q0 = np.array([0.2, 0.6, 1.1])
    qm, qmd = initial_motor_state(pm, q0, np.zeros(3))
    x = _state(q0, np.zeros(3), qm, qmd)
    W = Workspace(3)
    out = np.zeros(3, OUTPUT)
    plant_step(pm.joints, pm.spec, x, robot.gravity(q0), np.zeros(3), out, 0, W.work, W.scratch)
    np.testing.assert_allclose(out["qdd"], 0.0, atol=1e-9)


def test_rigid_limit_matches_the_ideal_plant():
    """A stiff transmission without play and Fs = Fc tends to the rigid joint: after 0.2 s
    of the same voltages the link angles differ from the ideal plant's by the order of
    the deflection tau / K (a few 1e-5 rad at K = 2e5 N m/rad), and four times stiffer
    brings them about four times closer (the 1/K convergence)."""
    robot = sb.build()
    q0 = np.array([0.3, 0.5, 1.2])
    u = np.array([5.0, 4.0, -3.0])
    pr = PlantModel.build(robot, DRIVE_VOLTAGE, PlantOptions(substeps=40), 1e-3)
    a = _run(pr, _state(q0, np.zeros(3), q0, np.zeros(3)), u, 200, 40)
    err = []
    for K in (2e5, 8e5):
        opts = PlantOptions(
            drivetrain=(Drivetrain(stiffness=K, damping=0.2 * math.sqrt(K)),) * 3,
            stribeck=((1.0,), 0.02),
            substeps=40,
        )
        ps = PlantModel.build(robot, DRIVE_VOLTAGE, opts, 1e-3)
        qm0, _ = initial_motor_state(ps, q0, np.zeros(3))
        s = _run(ps, _state(q0, np.zeros(3), qm0, np.zeros(3)), u, 200, 40)
        err.append(np.abs(s["q"] - a["q"]).max())
    assert err[0] < 4e-5
    assert 2.5 < err[0] / err[1] < 6


def test_bad_drivetrains_are_refused_by_field():
    with pytest.raises(ValidationError, match="plant.drivetrain.stiffness"):
        Drivetrain(stiffness=0.0)
    with pytest.raises(ValidationError, match="plant.drivetrain"):
        PlantModel.build(sb.build(), DRIVE_VOLTAGE, PlantOptions(drivetrain=(None,)), 1e-3)
    with pytest.raises(ValidationError, match="plant.compute_delay"):
        PlantOptions(compute_delay=2)
    with pytest.raises(ValidationError, match="plant.preset"):
        PlantOptions(preset="nope")
    named = PlantOptions(preset="scorbot-er-v-plus/realistic")
    assert replace(named, preset=None) == PlantOptions(**sb.realistic_settings())
    assert named.realistic and named.compute_delay == 1


def _scenario(**kw) -> Scenario:
    robot, settings = sb.realistic_nominal()
    opts = PlantOptions(**settings)
    t = np.arange(0, 0.61, 0.01)
    q = np.stack([0.3 + 0.4 * np.sin(2 * t), 0.5 + 0.2 * t, 1.2 - 0.3 * np.sin(3 * t)], axis=1)
    ref = Sampled(t, q)
    base = dict(
        robot=robot, controller=scorbot_paper.pid_table5(model=robot), reference=ref, duration=0.6,
        plant=opts, sensors=Sensors.encoders(),
    )  # fmt: skip
    base.update(kw)
    return Scenario(**base)


def test_compiled_and_python_paths_agree_on_the_realistic_plant():
    sc = _scenario()
    a, b = simulate(sc), simulate(sc, compiled=False)
    for f in ("q", "qd", "voltage", "q_meas", "command"):
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-12)
    # the encoder reads the motor side: q_meas differs from the link by the deflection
    assert np.abs(a.q_meas - a.q).max() > 2 * sb.BACKLASH[0]


def test_computation_delay_applies_each_command_one_sample_later():
    sc = _scenario(duration=0.02)
    model = build_model(
        sc.robot, sc.controller, sc.reference, duration_samples=20, Ts=1e-3, plant=sc.plant,
        sensors=sc.sensors, events=(), seed=0,
    )  # fmt: skip
    data = SimData(model, sc.reference.evaluate(np.zeros(1))[0][0], np.zeros(3))
    us = [np.array([1.0 + k, -2.0, 0.5 * k]) for k in range(10)]
    for u in us:
        step(model, data, u)
    cmd = data.log["command"][:10]
    np.testing.assert_array_equal(cmd[0], 0.0)
    np.testing.assert_array_equal(cmd[1:], np.array(us[:-1]))
