"""Tests of the closed-loop simulation (armbench.sim.simulate) against independent references:
scipy's DOP853 on the same sampled-data loop, energy conservation and the RK4 order,
the textbook PD steady-state error under a constant disturbance, closed-form falls during
a power failure, the sensor models, events, errors and result storage."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin
import pyarrow.csv as pcsv
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from armbench.control.base import Controller, Measurement, Reference, SimContext
from armbench.control.pd import PD
from armbench.model import robots
from armbench.model.actuators import Actuator
from armbench.model.robot import DH, Robot
from armbench.model.robots import onelink, scorbot
from armbench.motion.trajectory import Constant, Quintic
from armbench.sim.events import Payload, PowerFailure, TorquePulse, TorqueStep
from armbench.sim.plant import PlantOptions
from armbench.sim.result import SIGNALS, load_result
from armbench.sim.sensors import Sensors
from armbench.sim.simulate import Scenario, simulate
from armbench.util.errors import DivergenceError, ValidationError

# ------------------------------------------------------------------ test controllers
# name "" keeps them out of the controller registry


@dataclass(frozen=True)
class Zero(Controller):
    """Commands nothing: the passive plant."""

    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        return np.zeros(r.q.shape[0])


@dataclass(frozen=True)
class NegativeDamping(Controller):
    """u = +c qd: pumps energy in, so the speed grows without bound."""

    c: float = 50.0

    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        return self.c * y.qd


@dataclass(frozen=True)
class NaNAfter(Controller):
    """Zero torque, then NaN on ``joint`` from ``t_bad`` on (a broken controller)."""

    t_bad: float = 0.01
    joint: int = 1

    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        u = np.zeros(r.q.shape[0])
        if t >= self.t_bad - 1e-12:
            u[self.joint] = math.nan
        return u


@dataclass(frozen=True)
class Probe(Controller):
    """Passes through to ``inner`` and records what the controller saw at each call."""

    inner: Controller | None = None
    outputs = ("torque", "voltage")

    def __post_init__(self) -> None:
        object.__setattr__(self, "Ts", self.inner.Ts)
        object.__setattr__(self, "output_kind", self.inner.output)
        super().__post_init__()

    def init_state(self, ctx: SimContext) -> Any:
        return {"inner": self.inner.init_state(ctx), "t": [], "q": [], "qd": [], "qdd": []}

    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        state["t"].append(t)
        state["q"].append(y.q.copy())  # y is a view of the loop's buffer
        state["qd"].append(y.qd.copy())
        state["qdd"].append(y.qdd.copy())
        return self.inner.step(state["inner"], t, y, r)

    def stats(self, state: Any) -> dict[str, Any]:
        return {k: np.array(state[k]) for k in ("t", "q", "qd", "qdd")}


# ------------------------------------------------------------------ arms


@pytest.fixture(scope="module")
def scorbot_arm() -> Robot:
    return robots.load("scorbot-er-v-plus")


def without_coulomb(robot: Robot) -> Robot:
    links = [replace(lk, Fc_pos=0.0, Fc_neg=0.0) for lk in robot.links]
    return Robot(robot.name + " (no Coulomb)", links, gravity=robot.gravity_acc)


def motor_pendulum(mass: float = 1.0, length: float = 0.3) -> Robot:
    """A uniform rod turning in a vertical plane (theta from the horizontal, as the
    textbook's one-link arm) driven by the SCORBOT's Pittman gear motor, no link friction."""
    act = Actuator(scorbot.PITTMAN_GM9413, gear_ratio=scorbot.GEAR, encoder_counts=96)
    body = dict(
        mass=mass,
        com=np.array([-length / 2, 0.0, 0.0]),
        inertia=np.diag([0.0, mass * length**2 / 12, mass * length**2 / 12]),
        tau_max=act.tau_max,
        actuator=act,
    )
    return Robot.from_dh(
        "motor-pendulum", [DH(a=length, alpha=0.0, d=0.0)], [body], gravity=(0.0, -9.81, 0.0)
    )


# ------------------------------------------------------------------ accuracy of the loop


def test_rk4_loop_matches_dop853_with_zoh() -> None:
    """SCORBOT (Coulomb friction removed: a smooth plant), voltage PD with ideal sensing, 5 s
    quintic move. Reference: solve_ivp DOP853 (rtol 1e-10, atol 1e-12) integrated sample by
    sample with the command computed from the true state at the sample start and held, and
    the quasi-static motor written out: i = (V - Ke N qd) / R, tau = N Kt i - N^2 Bm qd -
    Fv qd, qdd = ABA(M + N^2 Jm). Measured max |q error| 8e-11 rad (h = 1 ms)."""
    robot = without_coulomb(robots.load("scorbot-er-v-plus"))
    Kp, Kv = np.array([60.0, 80.0, 60.0]), np.array([1.0, 1.5, 1.0])
    Ts = 5e-3
    sc = Scenario(
        robot=robot,
        controller=PD(Kp, Kv, Ts=Ts, output_kind="voltage"),
        reference=Quintic([0.0, 0.3, 0.0], [0.8, 0.9, -0.5], 3.0),
        duration=5.0,
        sensors=Sensors.ideal(),
        plant=PlantOptions(substeps=5),
    )
    r = simulate(sc)
    assert not r.saturated.any()  # the reference ODE has no clipping
    acts = robot.actuators
    N = np.array([a.ratio for a in acts])
    Kt, Ke, R, Bm = (np.array([getattr(a.motor, f) for a in acts]) for f in ("Kt", "Ke", "R", "Bm"))
    model, data = robot.model_actuated, robot.model_actuated.createData()
    np.testing.assert_allclose(model.armature, N**2 * np.array([a.motor.Jm for a in acts]))

    def f(t: float, x: np.ndarray, V: np.ndarray) -> np.ndarray:
        q, qd = x[:3], x[3:]
        i = (V - Ke * N * qd) / R
        tau = N * Kt * i - N * N * Bm * qd - robot.Fv * qd
        return np.r_[qd, pin.aba(model, data, q, qd, tau)]

    x = np.r_[r.q[0], r.qd[0]]
    Q = [x[:3]]
    for k in range(len(r.t) - 1):
        V = Kp * (r.q_ref[k] - x[:3]) + Kv * (r.qd_ref[k] - x[3:])
        s = solve_ivp(
            f, (r.t[k], r.t[k + 1]), x, method="DOP853", rtol=1e-10, atol=1e-12, args=(V,)
        )
        x = s.y[:, -1]
        Q.append(x[:3])
    err = np.max(np.abs(np.array(Q) - r.q))
    assert np.max(np.abs(r.q[-1] - r.q[0])) > 0.4  # a real move
    assert err < 1e-8, err


def _energy_drift(robot: Robot, q0: np.ndarray, qd0: np.ndarray, substeps: int) -> float:
    sc = Scenario(
        robot=robot,
        controller=Zero(),
        reference=Constant(q0),
        q0=q0,
        qd0=qd0,
        duration=3.0,
        sensors=Sensors.ideal(),
        plant=PlantOptions(substeps=substeps),
    )
    r = simulate(sc)
    E = np.array(
        [
            robot.kinetic_energy(q, v) + robot.potential_energy(q)
            for q, v in zip(r.q, r.qd, strict=True)
        ]
    )
    return float(np.max(np.abs(E - E[0])))


def test_passive_arm_conserves_energy_with_rk4_order(scorbot_arm: Robot) -> None:
    """The SCORBOT links without friction or motors, zero torque, swinging freely for 3 s
    (E0 = 42.6 J, speeds up to 35 rad/s): total energy drifts by 6.2e-10 J at h = 0.25 ms
    and 16x less at h = 0.125 ms (RK4 is fourth order: 2^4)."""
    links = [replace(lk, Fv=0.0, Fc_pos=0.0, Fc_neg=0.0, actuator=None) for lk in scorbot_arm.links]
    robot = Robot("passive scorbot", links, gravity=scorbot_arm.gravity_acc)
    q0, qd0 = np.array([0.0, 0.9, -0.6]), np.array([1.5, 0.0, 1.0])
    d4 = _energy_drift(robot, q0, qd0, substeps=4)
    d8 = _energy_drift(robot, q0, qd0, substeps=8)
    assert d4 < 2e-9, d4
    assert 12.0 < d4 / d8 < 20.0, d4 / d8


# ------------------------------------------------------------------ disturbances


@pytest.mark.parametrize("arm", ["one-link", "scorbot-base"])
def test_constant_disturbance_steady_state_error(arm: str) -> None:
    """Robotics and Control Eq. 8.51: a PD-held joint under a constant disturbance torque d
    settles with error e_ss = d / Kp (q_ref - q = -d / Kp). No gravity on the joint (the
    one-link arm with g = 0; the SCORBOT's vertical base axis), no Coulomb friction."""
    if arm == "one-link":
        robot = robots.load("one-link", g=0.0)
        Kp, Kv, q_ref, d = np.array([100.0]), np.array([20.0]), [0.0], 5.0
    else:
        robot = without_coulomb(robots.load("scorbot-er-v-plus"))
        Kp, Kv, q_ref, d = (
            np.array([50.0, 80.0, 60.0]),
            np.array([5.0, 6.0, 4.0]),
            [0.2, 1.2, 0.3],
            2.0,
        )
    sc = Scenario(
        robot=robot,
        controller=PD(Kp, Kv),
        reference=Constant(q_ref),
        duration=2.0,
        sensors=Sensors.ideal(),
        events=(TorqueStep(t=0.1, joint=0, torque=d),),
    )
    r = simulate(sc)
    np.testing.assert_allclose(r.e[:100, 0], 0.0, atol=1e-6)  # held before the step
    np.testing.assert_allclose(r.e[-1, 0], -d / Kp[0], rtol=1e-4)
    assert r.disturbance[99, 0] == 0.0 and r.disturbance[100, 0] == d


def test_torque_pulse_applies_only_during_its_window() -> None:
    robot = robots.load("one-link", g=0.0)
    sc = Scenario(
        robot=robot,
        controller=PD(100.0, 20.0),
        reference=Constant([0.0]),
        duration=0.5,
        sensors=Sensors.ideal(),
        events=(TorquePulse(t=0.1, joint=0, torque=3.0, width=0.05),),
    )
    r = simulate(sc)
    on = np.flatnonzero(r.disturbance[:, 0])
    assert (on[0], on[-1], on.size) == (100, 149, 50)
    assert np.max(np.abs(r.q[:, 0])) > 1e-3


def _hold_point(Kp: float, gravity_torque) -> tuple[float, float]:
    """q where the PD (reference 0) balances the gravity torque G(q)."""
    q0 = brentq(lambda q: Kp * (0.0 - q) - gravity_torque(q), -1.0, 1.0, xtol=1e-15)
    return q0, gravity_torque(q0)


def test_power_failure_torque_mode_free_fall() -> None:
    """One-link arm (Example 8.4: I = 4/3 kg m^2, G = 14.7 N m) held near horizontal by PD
    torque control; 50 samples (50 ms) of zero torque: it falls by 1/2 (G cos q0 / I) T^2
    (1 - B T / 3I) = 13.75 mrad (viscous B to first order). Neglected: the change of cos q
    over the fall (|sin q0| dq / 3 ~ 2e-4 relative): 0.1 % tolerance (measured 1e-4).
    Without the B term the fall differs by 0.13 %. After the failure the PD restores the
    hold."""
    I, _ = onelink.textbook_dynamics(0.0)
    Kp = 400.0
    q0, g0 = _hold_point(Kp, lambda q: onelink.textbook_dynamics(q)[1])
    N, k0 = 50, 200
    sc = Scenario(
        robot=robots.load("one-link"),
        controller=PD(Kp, 40.0),
        reference=Constant([0.0]),
        q0=np.array([q0]),
        duration=1.5,
        sensors=Sensors.ideal(),
        events=(PowerFailure(t=k0 * 1e-3, samples=N),),
    )
    r = simulate(sc)
    np.testing.assert_allclose(r.q[: k0 + 1, 0], q0, atol=1e-12)  # at rest until then
    assert np.all(r.command[k0 : k0 + N] == 0.0) and r.command[k0 + N, 0] != 0.0
    assert np.all(r.command[:k0, 0] != 0.0)
    fall = r.q[k0 + N, 0] - r.q[k0, 0]
    T, B = N * 1e-3, onelink.B
    np.testing.assert_allclose(fall, -0.5 * g0 / I * T**2 * (1 - B * T / (3 * I)), rtol=1e-3)
    np.testing.assert_allclose(r.q[-1, 0], q0, atol=1e-5)


def test_power_failure_voltage_mode_back_emf_braking() -> None:
    """Rod (1 kg, 0.3 m) on a Pittman gear motor, held by voltage PD; zero volts for 50 ms
    shorts the armature: J qdd = -G cos q0 - b qd with J = m l^2 / 3 + N^2 Jm and
    b = N^2 (Kt Ke / R + Bm), a first-order fall dq(T) = -(G cos q0 / b) (T - tau (1 -
    exp(-T / tau))), tau = J / b = 25 ms (free fall would be 1.8x deeper). Neglected: the
    change of cos q over the 14 mrad fall (|sin q0| dq / 3 ~ 2e-4 relative): 0.1 %
    tolerance (measured 1.8e-4)."""
    robot = motor_pendulum()
    a = robot.actuators[0]
    m = a.motor
    N = a.ratio
    J = 1.0 * 0.3**2 / 3 + a.reflected_inertia
    b = N * N * (m.Kt * m.Ke / m.R + m.Bm)
    G = 1.0 * 9.81 * 0.15
    Kp = 50.0
    # at rest the PD voltage drives i = V / R: N Kt V / R balances G cos q
    q0, g0 = _hold_point(Kp * a.torque_per_volt, lambda q: G * math.cos(q))
    np.testing.assert_allclose(robot.gravity(np.array([q0]))[0], g0, rtol=1e-12)
    n_off, k0 = 50, 100
    sc = Scenario(
        robot=robot,
        controller=PD(Kp, 0.0, output_kind="voltage"),
        reference=Constant([0.0]),
        q0=np.array([q0]),
        duration=0.8,
        sensors=Sensors.ideal(),
        events=(PowerFailure(t=k0 * 1e-3, samples=n_off),),
    )
    r = simulate(sc)
    np.testing.assert_allclose(r.q[: k0 + 1, 0], q0, atol=1e-12)
    assert np.all(r.voltage[k0 : k0 + n_off] == 0.0)
    # shorted armature: the current is the back-EMF's alone
    sl = slice(k0, k0 + n_off)
    np.testing.assert_allclose(r.current[sl, 0], -m.Ke * N * r.qd[sl, 0] / m.R, rtol=1e-12)
    T, tau = n_off * 1e-3, J / b
    expected = -(g0 / b) * (T - tau * (1 - math.exp(-T / tau)))
    fall = r.q[k0 + n_off, 0] - r.q[k0, 0]
    np.testing.assert_allclose(fall, expected, rtol=1e-3)
    assert abs(fall) < 0.7 * 0.5 * g0 / J * T**2  # braked, unlike the free fall
    np.testing.assert_allclose(r.q[-1, 0], q0, atol=1e-5)


def test_payload_grasp_sags_and_release_restores() -> None:
    """One-link arm, PD held: a 0.5 kg payload at the tip (Example 8.4's point load grows
    to 1.5 kg) moves the hold point to the loaded balance Kp (0 - q) = G_L cos q; the
    release brings it back. Hold points from the textbook's closed-form gravity torque."""
    Kp = 400.0
    q_un, _ = _hold_point(Kp, lambda q: onelink.textbook_dynamics(q)[1])
    q_ld, _ = _hold_point(Kp, lambda q: onelink.textbook_dynamics(q, m_load=1.5)[1])
    assert q_ld < q_un - 0.01
    sc = Scenario(
        robot=robots.load("one-link"),
        controller=PD(Kp, 50.0),
        reference=Constant([0.0]),
        q0=np.array([q_un]),
        duration=2.6,
        sensors=Sensors.ideal(),
        events=(Payload(t=0.2, mass=0.5), Payload(t=1.4, mass=0.0)),
    )
    r = simulate(sc)
    np.testing.assert_allclose(r.q[200, 0], q_un, atol=1e-12)
    np.testing.assert_allclose(r.q[1400, 0], q_ld, atol=1e-6)
    np.testing.assert_allclose(r.q[-1, 0], q_un, atol=1e-6)
    assert r.q[201:1400, 0].min() < q_ld  # the grasp transient overshoots downwards


# ------------------------------------------------------------------ sensors


def _quintic_scorbot(robot: Robot, sensors: Sensors, duration: float = 0.6, **kw: Any) -> Scenario:
    return Scenario(
        robot=robot,
        controller=kw.pop("controller", PD([60, 80, 60], [1.0, 1.5, 1.0], output_kind="voltage")),
        reference=Quintic([0.0, 0.3, 0.0], [0.5, 0.6, -0.4], 0.5),
        duration=duration,
        sensors=sensors,
        **kw,
    )


def _resolution(robot: Robot) -> np.ndarray:
    return np.array([2 * math.pi / (a.encoder_counts * a.ratio) for a in robot.actuators])


def test_encoder_quantization(scorbot_arm: Robot) -> None:
    """q_meas is the nearest encoder count: an integer number of counts
    (2 pi / (96 N) rad), within half a count of q, and it moves by whole counts."""
    r = simulate(_quintic_scorbot(scorbot_arm, Sensors()))
    res = _resolution(scorbot_arm)
    assert res[0] != res[1]  # base belt: its own resolution
    counts = r.q_meas / res
    np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-9)
    assert np.all(np.abs(r.q_meas - r.q) <= res / 2 * (1 + 1e-12))
    dq = np.diff(r.q_meas, axis=0)
    np.testing.assert_allclose(dq, np.round(dq / res) * res, rtol=0, atol=1e-12)
    steps = np.round(dq / res)
    assert np.any(steps == 1) and np.any(steps == -1)  # single counts at low speed
    assert np.all(np.abs(steps) <= np.ceil(np.max(np.abs(r.qd), axis=0) * 1e-3 / res) + 1)


def test_velocity_by_backward_difference(scorbot_arm: Robot) -> None:
    """velocity="difference": the controller sees (q_meas[k] - q_meas[k-1]) / Ts (the true
    velocity at the first sample) and qdd as the difference of that."""
    qd0 = np.array([0.1, -0.2, 0.15])
    sc = _quintic_scorbot(scorbot_arm, Sensors(velocity="difference"), qd0=qd0)
    sc = sc.replace(controller=Probe(sc.controller))
    r = simulate(sc)
    seen = r.controller_stats
    np.testing.assert_array_equal(seen["q"], r.q_meas)
    np.testing.assert_array_equal(seen["qd"][0], qd0)
    np.testing.assert_allclose(
        seen["qd"][1:], np.diff(r.q_meas, axis=0) / 1e-3, rtol=1e-12, atol=1e-9
    )
    np.testing.assert_allclose(
        seen["qdd"][1:], np.diff(seen["qd"], axis=0) / 1e-3, rtol=1e-12, atol=1e-6
    )
    assert np.all(seen["qdd"][0] == 0.0)


def test_velocity_estimates_on_constant_acceleration() -> None:
    """Frictionless, gravity-free one-link arm under a constant torque from t = 0: q = A t^2
    / 2 with A = 1 rad/s^2. The backward difference reads A (t - Ts/2); the first-order
    filter (tau = 10 ms) lags the difference by A tau more: A (t - Ts/2 - tau)."""
    robot = robots.load("one-link", g=0.0, B=0.0)
    I, _ = onelink.textbook_dynamics(0.0)
    Ts, tau = 1e-3, 0.01
    seen = {}
    for mode in ("difference", "filter"):
        sc = Scenario(
            robot=robot,
            controller=Probe(Zero()),
            reference=Constant([0.0]),
            duration=0.5,
            sensors=Sensors(velocity=mode, velocity_tau=tau),
            events=(TorqueStep(t=0.0, joint=0, torque=I * 1.0),),
        )
        r = simulate(sc)
        seen[mode] = r.controller_stats["qd"][:, 0]
    t = r.t
    np.testing.assert_allclose(r.q[:, 0], t**2 / 2, rtol=1e-12, atol=1e-15)  # RK4 is exact
    np.testing.assert_allclose(seen["difference"][1:], t[1:] - Ts / 2, rtol=0, atol=1e-10)
    late = t > 0.3  # the filter's start-up transient ((10/11)^300 ~ 4e-13) has died out
    np.testing.assert_allclose(seen["filter"][late], t[late] - Ts / 2 - tau, rtol=0, atol=1e-10)


def test_velocity_filter_recurrence(scorbot_arm: Robot) -> None:
    """The filter is v_k = v_{k-1} + a (d_k - v_{k-1}), a = Ts / (Ts + tau), on the
    backward difference d_k of the quantized position."""
    tau = 0.004
    sc = _quintic_scorbot(scorbot_arm, Sensors(velocity="filter", velocity_tau=tau))
    r = simulate(sc.replace(controller=Probe(sc.controller)))
    qd_seen = r.controller_stats["qd"]
    a = 1e-3 / (1e-3 + tau)
    d = np.diff(r.q_meas, axis=0) / 1e-3
    v = np.empty_like(r.q_meas)
    v[0] = r.qd[0]
    for k in range(1, len(v)):
        v[k] = v[k - 1] + a * (d[k - 1] - v[k - 1])
    np.testing.assert_allclose(qd_seen, v, rtol=1e-10, atol=1e-10)
    # smoother than the raw difference, which jumps by whole counts per sample
    assert np.std(np.diff(qd_seen[:, 1])) < 0.5 * np.std(np.diff(d[:, 1]))


def test_noise_is_seeded_and_has_the_set_deviation() -> None:
    """Same seed: identical runs; another seed: different noise. One-link arm (no encoder):
    q_meas - q is the position noise, std 1e-3 (3001 samples: 5 % is ~4 standard errors)."""
    robot = robots.load("one-link")
    sens = Sensors(noise_q=1e-3, noise_qd=1e-2)
    sc = Scenario(
        robot=robot,
        controller=Probe(PD(400.0, 40.0)),
        reference=Constant([0.3]),
        duration=3.0,
        sensors=sens,
        seed=7,
    )
    a, b, c = simulate(sc), simulate(sc), simulate(sc.replace(seed=8))
    np.testing.assert_array_equal(a.q_meas, b.q_meas)
    np.testing.assert_array_equal(a.q, b.q)
    assert not np.array_equal(a.q_meas, c.q_meas)
    nq = a.q_meas[:, 0] - a.q[:, 0]
    nv = a.controller_stats["qd"][:, 0] - a.qd[:, 0]
    assert abs(np.std(nq) / 1e-3 - 1) < 0.05 and abs(np.mean(nq)) < 1e-4
    assert abs(np.std(nv) / 1e-2 - 1) < 0.05
    assert abs(np.corrcoef(nq, nv)[0, 1]) < 0.1  # independent draws


def test_measurement_delay(scorbot_arm: Robot) -> None:
    """delay = d samples: the controller sees the quantized position (and the velocity) of
    d samples earlier; before d samples exist, the first measurement."""
    d = 3
    sc = _quintic_scorbot(scorbot_arm, Sensors(delay=d))
    r = simulate(sc.replace(controller=Probe(sc.controller)))
    res = _resolution(scorbot_arm)
    quant = np.round(r.q / res) * res
    np.testing.assert_allclose(r.q_meas[d:], quant[:-d], rtol=0, atol=1e-15)
    np.testing.assert_allclose(r.q_meas[:d], np.broadcast_to(quant[0], (d, 3)), atol=1e-15)
    qd_seen = r.controller_stats["qd"]
    np.testing.assert_array_equal(qd_seen[d:], r.qd[:-d])
    assert np.max(np.abs(r.q_meas - quant)) > 10 * res.max()  # the delay is visible


# ------------------------------------------------------------------ determinism, rates


def test_same_scenario_same_arrays(scorbot_arm: Robot) -> None:
    sc = _quintic_scorbot(
        scorbot_arm,
        Sensors(velocity="filter", noise_q=1e-4, noise_qd=1e-3, delay=1),
        events=(TorqueStep(t=0.3, joint=2, torque=-0.5), PowerFailure(t=0.4, samples=5)),
    )
    a, b = simulate(sc), simulate(sc)
    for s in (*SIGNALS, "t", "controller_samples"):
        assert np.array_equal(getattr(a, s), getattr(b, s)), s


def test_multirate_controller_holds_its_command() -> None:
    """controller.Ts = 4 Ts: the controller runs at every 4th loop sample, on the
    measurement of that sample, and its command is held for 4 samples."""
    robot = robots.load("planar-2link")
    Kp, Kv = np.array([300.0, 200.0]), np.array([30.0, 20.0])
    sc = Scenario(
        robot=robot,
        controller=PD(Kp, Kv, Ts=4e-3),
        reference=Quintic([0.0, 0.5], [0.6, -0.2], 0.3),
        duration=0.4,
        Ts=1e-3,
        sensors=Sensors.ideal(),
    )
    r = simulate(sc)
    k = np.arange(len(r.t))
    np.testing.assert_array_equal(r.controller_samples, k % 4 == 0)
    np.testing.assert_array_equal(r.command, r.command[4 * (k // 4)])
    changed = np.flatnonzero(np.any(np.diff(r.command, axis=0) != 0, axis=1)) + 1
    assert changed.size > 50 and np.all(changed % 4 == 0)
    c = k % 4 == 0
    u = Kp * (r.q_ref[c] - r.q_meas[c]) + Kv * (r.qd_ref[c] - r.qd[c])
    np.testing.assert_allclose(r.command[c], u, rtol=1e-13, atol=1e-12)
    # the plant still integrates every loop sample: q differs between held samples
    assert np.all(np.any(np.diff(r.q[10:100], axis=0) != 0, axis=1))


# ------------------------------------------------------------------ divergence


def test_destabilizing_controller_raises_divergence() -> None:
    """Positive velocity feedback (u = +50 qd, clipped at tau_max = 100 N m) spins the
    gravity-free one-link arm up until |qd| passes max_speed = 20 rad/s. The error names
    time, joint and value, and they match an unbounded run stopped at that time."""
    robot = robots.load("one-link", g=0.0)
    sc = Scenario(
        robot=robot,
        controller=NegativeDamping(),
        reference=Constant([0.0]),
        qd0=np.array([0.1]),
        duration=2.0,
        sensors=Sensors.ideal(),
        plant=PlantOptions(max_speed=20.0),
    )
    with pytest.raises(DivergenceError) as ei:
        simulate(sc)
    e = ei.value
    assert (e.joint, e.quantity) == (0, "speed") and abs(e.value) > 20.0
    assert 0.05 < e.t < 1.0
    msg = str(e)
    assert f"t = {e.t:.6g} s" in msg and "joint 0 speed" in msg and f"{e.value:g}" in msg
    assert "bound 20" in msg
    free = simulate(sc.replace(plant=PlantOptions(max_speed=1e6), duration=e.t))
    assert free.qd[-1, 0] == e.value
    assert abs(free.qd[-2, 0]) <= 20.0


def test_nan_command_raises_divergence_naming_the_joint(scorbot_arm: Robot) -> None:
    sc = Scenario(
        robot=scorbot_arm,
        controller=NaNAfter(t_bad=0.01, joint=1),
        reference=Constant([0.0, 0.5, 0.0]),
        duration=0.1,
    )
    with pytest.raises(DivergenceError) as ei:
        simulate(sc)
    e = ei.value
    assert e.joint == 1 and e.quantity == "torque command" and math.isnan(e.value)
    assert e.t == pytest.approx(0.01, abs=1e-12)
    assert "joint 1 torque command = nan" in str(e) and "t = 0.01 s" in str(e)


def test_controller_returning_wrong_size_is_rejected(scorbot_arm: Robot) -> None:
    @dataclass(frozen=True)
    class Short(Controller):
        def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
            return np.zeros(2)

    sc = Scenario(
        robot=scorbot_arm, controller=Short(), reference=Constant([0.0, 0.5, 0.0]), duration=0.1
    )
    with pytest.raises(ValidationError) as ei:
        simulate(sc)
    assert ei.value.field == "controller" and "2 values, need 3" in str(ei.value)


# ------------------------------------------------------------------ validation


def _bad_scenarios():
    sc = robots.load("scorbot-er-v-plus")
    one = robots.load("one-link")
    pd3 = PD([10, 10, 10], [1, 1, 1])
    ref3 = Constant([0.0, 0.5, 0.0])
    base = dict(robot=sc, controller=pd3, reference=ref3, duration=1.0)
    return [
        ("negative Ts", dict(base, Ts=-1e-3), "Ts"),
        ("zero duration", dict(base, duration=0.0), "duration"),
        ("negative duration", dict(base, duration=-1.0), "duration"),
        ("nan duration", dict(base, duration=math.nan), "duration"),
        ("duration < Ts", dict(base, duration=5e-4), "duration"),
        ("event after end", dict(base, events=(TorqueStep(t=1.5, joint=0, torque=1.0),)),
         "events[0].t"),
        ("negative event time", dict(base, events=(PowerFailure(t=-0.1),)), "events[0].t"),
        ("unknown joint", dict(base, events=(PowerFailure(t=0.1), TorqueStep(t=0.5, joint=3))),
         "events[1].joint"),
        ("not an event", dict(base, events=("boom",)), "events[0]"),
        ("zero-sample power failure", dict(base, events=(PowerFailure(t=0.1, samples=0),)),
         "events[0].samples"),
        ("negative payload", dict(base, events=(Payload(t=0.1, mass=-1.0),)), "events[0].mass"),
        ("voltage without motors",
         dict(robot=one, controller=PD(10.0, 1.0, output_kind="voltage"),
              reference=Constant([0.0]), duration=1.0), "controller"),
        ("reference joints", dict(base, reference=Constant([0.0, 0.5])), "reference"),
        ("controller.Ts not a multiple", dict(base, controller=PD(10, 1, Ts=1.5e-3), Ts=1e-3),
         "controller.Ts"),
        ("controller faster than loop", dict(base, Ts=2e-3), "controller.Ts"),
        ("q0 shape", dict(base, q0=np.zeros(2)), "q0"),
        ("qd0 nan", dict(base, qd0=np.array([0.0, math.nan, 0.0])), "qd0"),
        ("robot", dict(base, robot="scorbot"), "robot"),
        ("controller type", dict(base, controller=None), "controller"),
    ]  # fmt: skip


BAD = _bad_scenarios()


@pytest.mark.parametrize("kw, field", [(k, f) for _, k, f in BAD], ids=[i for i, _, _ in BAD])
def test_bad_scenario_names_the_field(kw: dict, field: str) -> None:
    with pytest.raises(ValidationError) as ei:
        Scenario(**kw)
    assert ei.value.field == field
    assert str(ei.value).startswith(field + ": ")


def test_voltage_controller_on_motorless_arm_names_the_joints() -> None:
    robot = robots.load("planar-2link")
    with pytest.raises(ValidationError) as ei:
        Scenario(
            robot=robot,
            controller=PD([1, 1], [1, 1], output_kind="voltage"),
            reference=Constant([0.0, 0.0]),
            duration=0.1,
        )
    for lk in robot.links:
        assert lk.name in str(ei.value)


@pytest.mark.parametrize(
    "kw, field",
    [
        (dict(velocity="kalman"), "sensors.velocity"),
        (dict(velocity_tau=0.0), "sensors.velocity_tau"),
        (dict(noise_q=-1.0), "sensors.noise_q"),
        (dict(noise_qd=math.inf), "sensors.noise_qd"),
        (dict(delay=-1), "sensors.delay"),
        (dict(delay=1.5), "sensors.delay"),
    ],
)
def test_bad_sensors_name_the_field(kw: dict, field: str) -> None:
    with pytest.raises(ValidationError) as ei:
        Sensors(**kw)
    assert ei.value.field == field


# ------------------------------------------------------------------ result storage


@pytest.fixture(scope="module")
def disturbed_run(scorbot_arm: Robot):
    sc = _quintic_scorbot(
        scorbot_arm,
        Sensors(velocity="difference"),
        duration=0.8,
        events=(TorqueStep(t=0.6, joint=1, torque=1.0),),
    )
    return simulate(sc.replace(name="storage"))


def test_save_load_round_trip(disturbed_run, tmp_path) -> None:
    r = disturbed_run
    r.save(tmp_path / "run")
    b = load_result(tmp_path / "run")
    for s in SIGNALS:
        np.testing.assert_array_equal(getattr(b, s), getattr(r, s), err_msg=s)
        assert getattr(b, s).dtype == getattr(r, s).dtype, s
    np.testing.assert_array_equal(b.t, r.t)
    np.testing.assert_array_equal(b.controller_samples, r.controller_samples)
    meta = b.summary
    assert meta == r.summary
    assert meta.name == "storage" and meta.robot == "scorbot-er-v-plus"
    assert meta.events[0]["kind"] == "torque_step" and meta.events[0]["torque"] == 1.0
    assert meta.controller["params"]["Kp"] == [60.0, 80.0, 60.0]
    with pytest.raises(ValidationError) as ei:
        load_result(tmp_path / "missing")
    assert ei.value.field == "result"


def test_to_csv_has_header_and_values(disturbed_run, tmp_path) -> None:
    r = disturbed_run
    path = r.to_csv(tmp_path / "run.csv")
    header = path.read_text().splitlines()[0].replace('"', "").split(",")
    expect = ["t"] + [f"{s}_{j}" for s in SIGNALS for j in range(3)]
    assert header == expect + ["controller_sample"]
    table = pcsv.read_csv(path)
    assert table.num_rows == len(r.t)
    np.testing.assert_array_equal(table.column("q_1").to_numpy(), r.q[:, 1])
    np.testing.assert_array_equal(table.column("t").to_numpy(), r.t)


def test_result_metrics_find_the_disturbance_among_the_events(disturbed_run) -> None:
    """Result.metrics finds the TorqueStep's time among the events itself: its compensation
    time equals the one computed with the time given explicitly, and a time outside the run
    gives none."""
    r = disturbed_run
    m = r.metrics()
    t_step = r.summary.events[0]["t"]
    assert t_step == 0.6
    np.testing.assert_array_equal(m["compensation_time"], r.metrics(t_step)["compensation_time"])
    assert "compensation_time" not in r.metrics(t_disturbance=r.t[-1] + 1.0)


def test_progress_callback_is_called(scorbot_arm: Robot) -> None:
    seen: list[float] = []
    simulate(_quintic_scorbot(scorbot_arm, Sensors(), duration=0.2), progress=seen.append)
    assert seen[0] == 0.0 and 90 <= len(seen) <= 101
    assert np.all(np.diff(seen) > 0) and seen[-1] < 1.0


# ---------------------------------------------------------------- branched runs


def _branch_case(label: str = "PID"):
    from armbench.studies import scorbot as study

    # the rigid arm with ideal sensing: an encoder count flipped by the MPC's solver
    # tolerance (1e-5 V) would make the realistic plant's branches part by whole counts
    base = study.scenario(label, short=True, disturbance=False, plant="ideal", sensing="ideal")
    dist = base.replace(events=(TorqueStep(t=1.5, joint=2, torque=2.0),))
    return base, dist


@pytest.mark.parametrize("label", ["PID", "MPC+G"])
def test_branches_reproduce_the_separate_runs(label):
    from armbench.sim.simulate import simulate_branches

    base, dist = _branch_case(label)
    b, br = simulate_branches(base, {"d": dist}, at=1.5)
    ref_b, ref_d = simulate(base), simulate(dist)
    # identical for stateless-copyable controllers; the MPC's fresh OSQP problems are warm
    # started from the last plan, which moves the solution by the solver tolerance only
    tol = 0.0 if label == "PID" else 1e-7
    np.testing.assert_allclose(b.q, ref_b.q, rtol=0, atol=tol)
    np.testing.assert_allclose(br["d"].q, ref_d.q, rtol=0, atol=tol)
    np.testing.assert_allclose(br["d"].command, ref_d.command, rtol=0, atol=1e3 * tol)
    # the branch's history is the base's
    k = int(round(1.5 / base.Ts))
    assert np.array_equal(br["d"].q[:k], b.q[:k])
    assert not np.array_equal(br["d"].q[k + 10 :], b.q[k + 10 :])


def test_branch_that_differs_before_the_branch_time_is_refused():
    from armbench.sim.simulate import simulate_branches

    base, _ = _branch_case()
    early = base.replace(events=(TorqueStep(t=0.5, joint=2, torque=2.0),))
    with pytest.raises(ValidationError, match="before the branch time"):
        simulate_branches(base, {"early": early}, at=1.5)
    other = base.replace(seed=base.seed + 1)
    with pytest.raises(ValidationError, match="only the events may differ"):
        simulate_branches(base, {"other": other}, at=1.5)
    with pytest.raises(ValidationError, match="at"):
        simulate_branches(base, {}, at=99.0)
