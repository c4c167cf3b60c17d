"""Tests of armbench.sim.plant: the compiled articulated-body algorithm against pinocchio.aba,
the actuator path (plant docstring; Craig Eqs. 8.29-8.32) against a hand computation,
whole runs against an RK4 loop over pinocchio.aba written here (computation delay
included), and saturation flags."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from armbench.control.pd import PD
from armbench.model import robots
from armbench.model.actuators import Actuator, DCMotor
from armbench.model.robot import DH, Robot
from armbench.motion.trajectory import Constant, Quintic
from armbench.sim.events import TorqueStep
from armbench.sim.plant import (
    DRIVE_CURRENT,
    DRIVE_TORQUE,
    DRIVE_VOLTAGE,
    HAVE_NUMBA,
    OUTPUT,
    STATE,
    PlantModel,
    PlantOptions,
    Workspace,
    aba,
    plant_step,
)
from armbench.sim.sensors import Sensors
from armbench.sim.simulate import Scenario, simulate
from armbench.util.errors import ValidationError

RNG_SEED = 20240612
needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed")


@pytest.fixture(scope="module")
def scorbot() -> Robot:
    return robots.load("scorbot-er-v-plus")


def rp_robot() -> Robot:
    """A small R-P arm (revolute shoulder, prismatic boom) with a motor on each joint."""
    motor = DCMotor(Kt=0.05, Ke=0.05, R=2.0, L=1e-3, Jm=1e-5, Bm=2e-5, V_max=24.0, I_max=5.0)
    bodies = [
        dict(
            mass=2.0,
            com=[0.0, -0.05, 0.02],
            inertia=np.diag([0.02, 0.03, 0.015]),
            Fv=0.05,
            actuator=Actuator(motor, 50.0, encoder_counts=500),
        ),
        dict(
            mass=1.5,
            com=[0.01, 0.0, -0.2],
            inertia=np.diag([0.05, 0.05, 0.002]),
            q_min=0.1,
            q_max=0.8,
            Fv=0.5,
            actuator=Actuator(motor, 200.0, encoder_counts=500),
        ),
    ]
    dh = [DH(a=0.0, alpha=math.pi / 2, d=0.3), DH(a=0.0, alpha=0.0, d=0.0, joint_type="P")]
    return Robot.from_dh("test-rp", dh, bodies)


def _arms() -> list[tuple[str, Robot]]:
    arms = [(name, robots.load(name)) for name in robots.names()]
    if not any("prismatic" in r.joint_types for _, r in arms):
        arms.append(("test-rp", rp_robot()))
    arms.append(("test-rp-payload", rp_robot().with_payload(0.7, (0.02, -0.01, 0.05))))
    sc = robots.load("scorbot-er-v-plus")
    arms.append(
        ("scorbot-payload", sc.with_payload(0.5, (0.01, 0.0, 0.03), np.diag([1e-3, 2e-3, 3e-3])))
    )
    return arms


ARMS = _arms()


# ------------------------------------------------------------------ compiled ABA


def _plant(robot: Robot, drive: int) -> PlantModel:
    return PlantModel.build(robot, drive, PlantOptions(max_speed=1e3), 1e-3)


def _state(q, qd) -> np.ndarray:
    x = np.zeros(len(q), STATE)
    x["q"], x["qd"] = q, qd
    return x


@pytest.mark.parametrize("name, robot", ARMS, ids=[a for a, _ in ARMS])
def test_compiled_aba_matches_pinocchio(name: str, robot: Robot) -> None:
    """Featherstone's ABA compiled over PlantModel's arrays equals pinocchio.aba on the
    actuated model (armature included) at random states, to 1e-10 relative."""
    n = robot.n
    pm = _plant(robot, DRIVE_CURRENT if robot.has_motors else DRIVE_TORQUE)
    W = Workspace(n)
    a0 = pm.spec[0]["a0"].copy()
    np.testing.assert_array_equal(pm.joints["armature"], robot.reflected_inertia)
    rng = np.random.default_rng(RNG_SEED)
    out = np.zeros(n)
    for _ in range(25):
        q = rng.uniform(robot.q_min, robot.q_max)
        qd = rng.normal(0.0, 2.0, n)
        tau = rng.normal(0.0, 5.0, n)
        aba(pm.joints, a0, q, qd, tau, out, W.work, W.scratch)
        ref = pin.aba(robot.model_actuated, robot.model_actuated.createData(), q, qd, tau)
        scale = max(1.0, float(np.max(np.abs(ref))))
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-10 * scale)


def test_compiled_aba_gravity_only_is_static_balance(scorbot: Robot) -> None:
    """With tau = g(q) and qd = 0 the arm is in static balance: qdd = 0 (to 1e-12)."""
    n = scorbot.n
    pm = _plant(scorbot, DRIVE_CURRENT)
    W = Workspace(n)
    out = np.zeros(n)
    q = np.array([0.3, 0.7, -0.4])
    a0 = pm.spec[0]["a0"].copy()
    aba(pm.joints, a0, q, np.zeros(n), scorbot.gravity(q), out, W.work, W.scratch)
    np.testing.assert_allclose(out, 0.0, atol=1e-12)
    assert np.max(np.abs(scorbot.gravity(q))) > 1.0  # the balance is not trivial


# ------------------------------------------------------------------ actuator path


def hand_actuator(robot: Robot, mode: int, u: np.ndarray, qd: np.ndarray):
    """Joint torque, voltage and current per the plant docstring, written out joint by joint."""
    tau, V, i = np.zeros(robot.n), np.zeros(robot.n), np.zeros(robot.n)
    for j, a in enumerate(robot.actuators):
        if mode == 0 or a is None:
            tau[j] = np.clip(u[j], -robot.tau_max[j], robot.tau_max[j])
            continue
        m, N = a.motor, a.ratio
        emf = m.Ke * N * qd[j]
        if mode == 1:
            V[j] = np.clip(u[j], -m.V_max, m.V_max)
            i[j] = np.clip((V[j] - emf) / m.R, -m.I_max, m.I_max)
        else:
            i[j] = np.clip(u[j] / (N * m.Kt), -m.I_max, m.I_max)
            V[j] = m.R * i[j] + emf
            if abs(V[j]) > m.V_max:
                V[j] = math.copysign(m.V_max, V[j])
                i[j] = (V[j] - emf) / m.R
        tau[j] = N * m.Kt * i[j] - N * N * m.Bm * qd[j]
    return tau, V, i


# joint 0 in the linear range, joint 1 beyond V_max, joint 2: |V| < V_max but the back-EMF
# drives the current past I_max (reversing at speed)
VOLT_CASE = (np.array([5.0, 30.0, -15.0]), np.array([0.2, -0.1, 1.5]))
# joint 0 in range, joint 1 at I_max (speed against the torque keeps V below V_max),
# joint 2 wants more current than V_max can drive at stall
TORQUE_CASE = (np.array([4.0, -20.0, 12.0]), np.array([0.3, 0.5, 0.0]))


@needs_numba
@pytest.mark.parametrize(
    "mode, case",
    [(DRIVE_VOLTAGE, VOLT_CASE), (DRIVE_CURRENT, TORQUE_CASE)],
    ids=["voltage", "torque"],
)
def test_plant_step_logs_actuator_equations(scorbot: Robot, mode: int, case) -> None:
    """plant_step with substeps=0 leaves the state alone and logs, at the sample instant,
    qdd (ABA with tau - F(qd) + tau_ext), tau (actuator torque alone), V and i as the
    actuator equations give them; every clipping branch is exercised."""
    n = scorbot.n
    u, qd = case
    q = np.array([0.1, 0.5, -0.3])
    text = np.array([0.7, -0.2, 0.1])
    x = _state(q, qd)
    x0 = x.copy()
    out = np.zeros(n, OUTPUT)
    pm = _plant(scorbot, mode)
    W = Workspace(n)
    bad = plant_step(pm.joints, pm.spec, x, u, text, out, 0, W.work, W.scratch)
    assert bad == -1
    for f in ("q", "qd", "i"):
        np.testing.assert_array_equal(x[f], x0[f])
    # a rigid joint is the two-inertia joint with the motor side equal to the link
    np.testing.assert_array_equal(x["qm"], x["q"])
    np.testing.assert_array_equal(x["qmd"], x["qd"])
    tau, V, i = hand_actuator(scorbot, mode, u, qd)
    # the case really hits the limits it claims to
    motors = [a.motor for a in scorbot.actuators]
    vmax = np.array([m.V_max for m in motors])
    imax = np.array([m.I_max for m in motors])
    if mode == 1:
        assert abs(V[1]) == vmax[1] and abs(i[2]) == imax[2] and abs(V[2]) < vmax[2]
    else:
        assert abs(i[1]) == imax[1] and abs(V[1]) < vmax[1] and abs(V[2]) == vmax[2]
    assert abs(i[0]) < imax[0] and abs(V[0]) < vmax[0]
    qdd = pin.aba(
        scorbot.model_actuated,
        scorbot.model_actuated.createData(),
        q,
        qd,
        tau - scorbot.friction(qd) + text,
    )
    np.testing.assert_allclose(out["qdd"], qdd, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out["tau"], tau, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(out["voltage"], V, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(out["current"], i, rtol=1e-13, atol=1e-13)


@needs_numba
def test_plant_step_torque_without_actuator_clips_at_tau_max() -> None:
    """Mode 0 (no actuator): tau = clip(u, tau_max); the logged V and i are zero."""
    robot = robots.load("one-link")
    u, qd = np.array([250.0]), np.array([0.4])
    x = _state([0.2], qd)
    out = np.zeros(1, OUTPUT)
    pm = _plant(robot, DRIVE_TORQUE)
    W = Workspace(1)
    plant_step(pm.joints, pm.spec, x, u, np.zeros(1), out, 0, W.work, W.scratch)
    tau_max = robot.tau_max[0]
    assert tau_max < 250.0
    qdd = robot.forward_dynamics(np.array([0.2]), qd, np.array([tau_max]))
    got = [out[f][0] for f in ("qdd", "tau", "voltage", "current")]
    np.testing.assert_allclose(got, [qdd[0], tau_max, 0.0, 0.0], rtol=1e-13, atol=1e-13)


# ------------------------------------------------------------------ whole runs: an oracle


def _oracle_run(robot: Robot, Kp, Kd, ref, Ts: float, K: int, delay: int, substeps: int):
    """The closed loop written out independently of armbench's kernels: a torque PD on
    the true state (ideal sensing), its command applied ``delay`` samples late (zero
    before), held over the sample, classical RK4 with pinocchio.aba over the link
    dynamics with the arm's joint friction. Returns q (K+1, n) and the applied command."""
    n = robot.n
    model, data = robot.model_actuated, robot.model_actuated.createData()
    t = np.arange(K + 1) * Ts
    rq, rqd, _ = ref.evaluate(t)
    q, qd = rq[0].astype(float).copy(), np.zeros(n)
    qs, us = [q.copy()], []
    held = np.zeros(n)
    h = Ts / substeps

    def f(q, qd, tau):
        return pin.aba(model, data, q, qd, np.clip(tau, -robot.tau_max, robot.tau_max)
                       - robot.friction(qd))  # fmt: skip

    for k in range(K):
        u_k = Kp * (rq[k] - q) + Kd * (rqd[k] - qd)
        u = held if delay else u_k
        held = u_k
        us.append(u.copy())
        for _ in range(substeps):
            a1 = f(q, qd, u)
            a2 = f(q + 0.5 * h * qd, qd + 0.5 * h * a1, u)
            a3 = f(q + 0.5 * h * (qd + 0.5 * h * a1), qd + 0.5 * h * a2, u)
            a4 = f(q + h * (qd + 0.5 * h * a2), qd + h * a3, u)
            v2, v3, v4 = qd + 0.5 * h * a1, qd + 0.5 * h * a2, qd + h * a3
            q = q + h / 6 * (qd + 2 * v2 + 2 * v3 + v4)
            qd = qd + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        qs.append(q.copy())
    return np.array(qs), np.array(us)


@needs_numba
@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("arm", ["planar-2link", "cartesian-2"])  # no motors: torque on the link
@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "python-step"])
def test_whole_run_equals_an_rk4_loop_over_pinocchio_aba(arm: str, delay: int, compiled: bool):
    """Both controller paths (the compiled whole run and the per-sample Python step)
    give the oracle's run to 1e-10, with and without one sample of computation delay.
    0.2's second engine (plant.engine = "pinocchio") applied the command at sample 1
    without the delay ([0.304, -0.204] on the planar arm instead of [0, 0])."""
    robot = robots.load(arm)
    n = robot.n
    Kp, Kd = np.full(n, 300.0), np.full(n, 25.0)
    ref = Quintic(np.zeros(n), np.full(n, 0.5), 0.3)
    Ts, K, substeps = 1e-3, 400, 2

    class PythonPD(PD):  # the same law with no compiled step: the per-sample path
        def compiled_step(self, state):
            return None

    law = (PD if compiled else PythonPD)(Kp, Kd)
    sc = Scenario(
        robot=robot, controller=law, reference=ref, duration=K * Ts, sensors=Sensors.ideal(),
        plant=PlantOptions(substeps=substeps, compute_delay=delay),
    )  # fmt: skip
    r = simulate(sc)
    q, u = _oracle_run(robot, Kp, Kd, ref, Ts, K, delay, substeps)
    assert r.q.shape == q.shape
    assert np.max(np.abs(q[-1] - q[0])) > 0.1  # the arm really moved
    np.testing.assert_allclose(r.command[:K], u, rtol=0, atol=1e-9 * max(1.0, np.abs(u).max()))
    np.testing.assert_allclose(r.q, q, rtol=0, atol=1e-10)
    # the law's output at sample k is the command applied at sample k + delay
    law_out = Kp * (r.q_ref - r.q) + Kd * (r.qd_ref - r.qd)
    np.testing.assert_allclose(r.command[delay:K], law_out[: K - delay], rtol=0, atol=1e-9)
    if delay:
        np.testing.assert_array_equal(r.command[0], np.zeros(n))


def test_there_is_no_second_engine() -> None:
    """One sample semantics: the 0.2 option that ran a Python copy of the sample is gone
    (it ignored the computation delay)."""
    with pytest.raises(TypeError):
        PlantOptions(engine="pinocchio")  # type: ignore[call-arg]


def test_logged_tau_excludes_the_disturbance() -> None:
    """tau is the actuator torque alone: after a TorqueStep, holding still, the PD torque
    balances it (tau = -d) while Result.disturbance carries d."""
    robot = robots.load("one-link", g=0.0)
    d = 4.0
    sc = Scenario(
        robot=robot,
        controller=PD(400.0, 40.0),
        reference=Constant([0.0]),
        duration=1.5,
        sensors=Sensors.ideal(),
        events=(TorqueStep(t=0.1, joint=0, torque=d),),
    )
    r = simulate(sc)
    np.testing.assert_allclose(r.tau[-1, 0], -d, rtol=1e-6)
    np.testing.assert_allclose(r.disturbance[-1, 0], d, rtol=0)
    # (friction subtracted and added back: equal to rounding)
    tau_cmd = np.clip(r.command, -robot.tau_max, robot.tau_max)
    np.testing.assert_allclose(r.tau, tau_cmd, rtol=0, atol=1e-12)


# ------------------------------------------------------------------ saturation


def test_voltage_and_current_saturation_flagged(scorbot: Robot) -> None:
    """SCORBOT base turning at 2 rad/s, voltage PD braking it. Joint 0: the command (-100 V)
    clips at -V_max and the current at -I_max; joint 1: a -12 V command (inside V_max)
    against a 2 rad/s back-EMF still drives the current past I_max. Both flagged, and the
    flags are exactly |command| > V_max or |i| = I_max over the run."""
    a0, a1 = scorbot.actuators[0], scorbot.actuators[1]
    sc = Scenario(
        robot=scorbot,
        controller=PD([1e-6, 1e-6, 50.0], [50.0, 6.0, 1.0], output_kind="voltage"),
        reference=Constant([0.0, 0.8, 0.0]),
        q0=np.array([0.0, 0.8, 0.0]),
        qd0=np.array([2.0, 2.0, 0.0]),
        duration=0.3,
        sensors=Sensors.ideal(),
    )
    r = simulate(sc)
    vmax, imax = a0.motor.V_max, a0.motor.I_max
    assert r.command[0, 0] == pytest.approx(-100.0, rel=1e-5)
    assert r.voltage[0, 0] == -vmax
    assert r.current[0, 0] == -imax
    # joint 1: the voltage passes through, the current clips
    assert r.command[0, 1] == pytest.approx(-12.0, rel=1e-5)
    assert r.voltage[0, 1] == r.command[0, 1]
    unclipped = (r.voltage[0, 1] - a1.motor.Ke * a1.ratio * 2.0) / a1.motor.R
    assert unclipped < -imax
    assert r.current[0, 1] == -imax
    assert r.saturated[0, 0] and r.saturated[0, 1]
    # joint torque at the clipped current (Bm drag at 2 rad/s included)
    N0 = a0.ratio
    tau0 = -N0 * a0.motor.Kt * imax - N0 * N0 * a0.motor.Bm * 2.0
    np.testing.assert_allclose(r.tau[0, 0], tau0, rtol=1e-13)
    # everywhere: |V| <= V_max, |i| <= I_max, flags as defined
    assert np.all(np.abs(r.voltage) <= vmax) and np.all(np.abs(r.current) <= imax)
    expect = (np.abs(r.command) > vmax) | (np.abs(r.current) >= imax * (1 - 1e-12))
    np.testing.assert_array_equal(r.saturated, expect)
    assert r.saturated.any() and not r.saturated[-1].any()  # braked to rest, unsaturated


def test_torque_mode_voltage_limit_flagged(scorbot: Robot) -> None:
    """Torque command through the current loop beyond what V_max drives at stall
    (N Kt V_max / R = 11.6 N m on the base): the torque delivered is the stall torque and
    the sample is flagged saturated."""
    a = scorbot.actuators[0]
    m = a.motor
    stall = a.ratio * m.Kt * m.V_max / m.R
    sc = Scenario(
        robot=scorbot,
        controller=PD([400.0, 1e-6, 1e-6], [0.0, 0.0, 0.0]),
        reference=Constant([0.05, 0.8, 0.0]),
        q0=np.array([0.0, 0.8, 0.0]),
        duration=0.01,
        sensors=Sensors.ideal(),
    )
    r = simulate(sc)
    assert r.command[0, 0] == pytest.approx(20.0) and 20.0 > stall
    assert r.voltage[0, 0] == m.V_max
    np.testing.assert_allclose(r.tau[0, 0], stall, rtol=1e-13)
    assert r.saturated[0, 0]
    assert not r.saturated[0, 1:].any()


def test_plant_options_validation() -> None:
    for kw, field in (
        (dict(substeps=0), "plant.substeps"),
        (dict(substeps=1.5), "plant.substeps"),
        (dict(max_speed=-1.0), "plant.max_speed"),
    ):
        with pytest.raises(ValidationError) as ei:
            PlantOptions(**kw)
        assert ei.value.field == field


def test_inductance_on_a_motor_without_one_is_refused() -> None:
    """The armature current needs L > 0 (0.2 returned NaN at the first step on the
    Stanford arm, whose motors have L = 0)."""
    robot = robots.load("stanford")
    assert any(a is not None and a.motor.L == 0 for a in robot.actuators)
    sc = Scenario(
        robot=robot, controller=PD([50.0] * 3, [5.0] * 3, output_kind="voltage"),
        reference=Constant(np.zeros(3)), duration=0.01, plant=PlantOptions(inductance=True),
    )  # fmt: skip
    with pytest.raises(ValidationError) as ei:
        simulate(sc)
    assert ei.value.field == "plant.inductance" and "L = 0" in str(ei.value)
