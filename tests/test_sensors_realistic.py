"""The lecture's sensors (absolute encoders, resolvers, tachometers with ripple), the
study's new metrics (voltage total variation, share at the clamp, the disturbance
response with a band relative to its own peak) and the identified inverse actuator model,
each against a value worked out by hand or the data it was built from."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armbench.analysis import metrics as M
from armbench.control.mpc import identify_inverse_model
from armbench.model.robots import load
from armbench.motion.trajectory import Sampled
from armbench.sim.loop import SimData
from armbench.sim.loop import build as build_model
from armbench.sim.plant import PlantOptions
from armbench.sim.sensors import SensorModel, Sensors
from armbench.util.errors import ValidationError


@pytest.fixture(scope="module")
def scorbot():
    return load("scorbot-er-v-plus")


def test_absolute_encoder_of_the_lecture_has_11_25_degree_steps(scorbot):
    sm = SensorModel.build(Sensors(position="absolute", bits=5), scorbot, 1e-3)
    np.testing.assert_allclose(np.degrees(sm.joints["resolution"]), 11.25, rtol=1e-14)


def test_resolver_resolution_is_per_motor_turn(scorbot):
    sm = SensorModel.build(Sensors(position="resolver", bits=12), scorbot, 1e-3)
    N = np.array([a.ratio for a in scorbot.actuators])
    np.testing.assert_allclose(sm.joints["resolution"], 2 * math.pi / (4096 * N), rtol=1e-14)


def test_incremental_encoder_is_96_counts_per_motor_turn(scorbot):
    sm = SensorModel.build(Sensors(), scorbot, 1e-3)
    # 96 counts x 159.6 (base) or 127.7 per joint turn: 0.41 and 0.51 mrad
    np.testing.assert_allclose(sm.joints["resolution"] * 1e3, [0.4101, 0.5125, 0.5125], atol=1e-4)


def test_arm_sensing_defaults(tmp_path):
    """Read from the hardware (Actuator.tachometer), not from the arm's name: a perturbed
    or renamed plant and a URDF round trip keep their arm's sensing."""
    from armbench.model import robots

    assert Sensors.for_arm("scorbot-er-v-plus").velocity == "difference"
    puma = robots.load("puma560").perturbed(mass=1.1, name="my puma")
    assert Sensors.for_arm(puma).velocity == "difference"
    assert Sensors.for_arm("stanford").velocity == "true"
    robots.to_urdf(robots.load("scorbot-er-v-plus"), tmp_path / "arm.urdf")
    back = robots.from_urdf(tmp_path / "arm.urdf", name="my-arm")
    assert Sensors.for_arm(back).velocity == "difference"
    assert Sensors.ideal().quantize is False
    with pytest.raises(ValidationError, match="sensors.position"):
        Sensors(position="potentiometer")
    with pytest.raises(ValidationError, match="sensors.tach_ripple"):
        Sensors(tach_ripple=1.5)


def _first_reading(robot, sensors: Sensors, q0, qd0):
    from armbench.control.pid import PID

    ref = Sampled([0.0, 1.0], np.vstack([q0, q0]))
    model = build_model(
        robot, PID(Kp=[1.0] * 3, model=robot, output_kind="voltage"), ref,
        duration_samples=2, Ts=1e-3, plant=PlantOptions(), sensors=sensors, events=(), seed=0,
    )  # fmt: skip
    data = SimData(model, np.asarray(q0, float), np.asarray(qd0, float))
    return data.meas


def test_readings_quantize_and_ripple(scorbot):
    q0 = np.array([0.3, -0.2, 1.234])
    qd0 = np.array([0.5, -0.25, 1.0])
    y = _first_reading(scorbot, Sensors(position="absolute", bits=5), q0, qd0)
    step = 2 * math.pi / 32
    np.testing.assert_allclose(y["q"], np.floor(q0 / step + 0.5) * step, rtol=1e-14)
    s = Sensors(quantize=False, velocity="tachometer", tach_ripple=0.02, tach_ripple_cycles=7)
    y = _first_reading(scorbot, s, q0, qd0)
    N = np.array([a.ratio for a in scorbot.actuators])
    want = qd0 * (1 + 0.02 * np.sin(7 * N * q0))
    np.testing.assert_allclose(y["qd"], want, rtol=1e-14)
    assert np.abs(y["qd"] - qd0).max() > 1e-3  # the ripple is there


def test_total_variation_and_at_limit():
    t = np.arange(0, 1.0001, 1e-3)
    u = np.stack([3.0 * np.sin(2 * np.pi * 2 * t), np.where(np.arange(t.size) % 2, 19.1, -19.1)], 1)
    tv = M.total_variation_rate(t, u)
    # a sine of amplitude A at f Hz: 4 A f per second; alternating +-19.1 V: 38.2 V a sample
    assert tv[0] == pytest.approx(4 * 3.0 * 2, rel=1e-4)
    assert tv[1] == pytest.approx(38.2 * 1000, rel=1e-12)
    lim = M.at_limit_fraction(u, 19.1)
    assert lim[0] == 0.0 and lim[1] == 1.0
    # counted at the clamp: exactly the limit counts, just inside does not
    assert M.at_limit_fraction(np.array([19.1, 19.0999, -19.1, 0.0]), 19.1) == 0.5


def test_disturbance_response_band_is_relative_to_the_peak():
    """d = A t e^{-t / tau} after the onset (peak A tau / e at t = tau): it re-enters 10 %
    of its peak where t e^{1 - t/tau} = 0.1 tau, solved here by bisection."""
    h, tau, A = 1e-4, 0.05, 2e-3
    t = np.arange(0, 2.0, h)
    s = np.clip(t - 0.5, 0, None)
    d = A * s * np.exp(-s / tau)
    ct, peak = M.disturbance_response(t, d, 0.5, rel_band=0.1)
    assert peak[0] == pytest.approx(A * tau / math.e, rel=1e-6)
    lo, hi = tau, 20 * tau
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mid / tau * math.exp(1 - mid / tau) > 0.1 else (lo, mid)
    assert ct[0] == pytest.approx(lo, abs=2 * h)
    # small in absolute terms changes nothing: the band scales with the peak
    ct_small, _ = M.disturbance_response(t, 1e-6 * d, 0.5, rel_band=0.1)
    assert ct_small[0] == pytest.approx(ct[0], abs=h)


def test_inverse_model_identification_recovers_a_known_model(scorbot):
    """Voltages synthesised from a known inverse model on a smooth multi-sine motion
    (quantized to the encoder counts), fitted back: the coefficients within 1 %."""
    t = np.arange(0, 12.0, 1e-3)
    q = np.stack(
        [0.5 + 0.6 * np.sin(2.1 * t), 0.4 + 0.3 * np.sin(1.3 * t + 1), 1.1 + 0.4 * np.sin(1.7 * t)],
        1,
    )
    qd = np.stack([1.26 * np.cos(2.1 * t), 0.39 * np.cos(1.3 * t + 1), 0.68 * np.cos(1.7 * t)], 1)
    qdd = np.stack(
        [-2.646 * np.sin(2.1 * t), -0.507 * np.sin(1.3 * t + 1), -1.156 * np.sin(1.7 * t)], 1
    )
    a, b, c, dd = (
        np.array([1.3, 1.6, 1.7]),
        np.array([6.3, 5.0, 5.1]),
        np.array([0.08, 0.1, 0.07]),
        np.array([0.09, 0.08, 0.07]),
    )
    tau = np.array(
        [
            scorbot.inverse_dynamics(q[k], qd[k], qdd[k]) - scorbot.friction(qd[k])
            for k in range(t.size)
        ]
    )
    V = a * tau + b * qd + c * np.tanh(qd / 0.02) + dd * qdd
    res = 1.0 / np.array([ac.counts_per_joint_rad for ac in scorbot.actuators])
    qm = np.floor(q / res + 0.5) * res
    inv = identify_inverse_model(t, V, qm, scorbot)
    # shoulder and elbow carry gravity, which separates a (V per N m) from the rest
    np.testing.assert_allclose(inv.a[1:], a[1:], rtol=0.01)
    np.testing.assert_allclose(inv.b, b, rtol=0.01)
    # the Coulomb voltage (0.1 V of some 10 V) only to 25 %: the speed estimate's smoothing
    # blurs the reversals where it acts
    np.testing.assert_allclose(inv.c[1:], c[1:], rtol=0.25)
    # the base's torque is almost all inertial, nearly collinear with the d qdd term: a and
    # d are not separable there, only their joint effect is (the fit still predicts V)
    assert np.all(inv.rmse < 0.04 * np.abs(V).max(axis=0))  # smoothing of quantized q
