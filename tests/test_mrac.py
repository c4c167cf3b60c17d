"""The decentralized MRAC (armbench.control.mrac): parameter counts of the three
subsystem models, the model's a and b0 against scipy's zero-order-hold discretization,
exact identification and deadbeat velocity tracking on a linear joint, position-error
decay (1 - c)^k, the Stanford arm's grasp and power failure for every control, and
loading from a scenario file."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest
from scipy.signal import cont2discrete

import armbench as ab
from armbench.control import names
from armbench.control.mrac import MRAC, model_prior, n_parameters
from armbench.io import scenarios as sf
from armbench.model import robots
from armbench.model.actuators import Actuator
from armbench.model.robot import DH, Robot
from armbench.model.robots.stanford import motors
from armbench.motion import trajectory as tr
from armbench.sim.events import Payload, PowerFailure
from armbench.sim.plant import PlantOptions
from armbench.studies import stanford_thesis
from armbench.util.errors import ValidationError

TS = 2.5e-3


def linear_joint() -> Robot:
    """One revolute joint, no gravity, viscous friction only, the Stanford joint-1 motor
    through a 100:1 gear: J qdd = -beta J qd + alpha J V exactly (quasi-static drive)."""
    act = Actuator(motors()[0], gear_ratio=100.0)
    body = dict(
        name="disk",
        mass=2.0,
        com=np.array([-0.1, 0.0, 0.0]),
        inertia=np.diag([0.01, 0.05, 0.05]),
        Fv=0.3,
        tau_max=act.tau_max,
        actuator=act,
    )
    return Robot.from_dh(
        "linear-joint",
        [DH(a=0.2, alpha=0.0, d=0.0)],
        [body],
        convention="standard",
        gravity=(0.0, 0.0, 0.0),
    )


def test_parameter_counts_are_the_thesis():
    assert [n_parameters(k, 3) for k in (1, 2, 3)] == [11, 3, 7]
    assert [n_parameters(k, 6) for k in (1, 2, 3)] == [20, 3, 13]
    arm = robots.load("stanford")
    for k, p in zip((1, 2, 3), (11, 3, 7), strict=True):
        res = ab.simulate(
            ab.Scenario(
                robot=arm, controller=stanford_thesis.mrac(k, model=arm),
                reference=tr.Constant([0.0, 1.5, 0.6]), duration=0.05, Ts=TS,
                sensors=ab.Sensors.ideal(),
            )
        )  # fmt: skip
        st = res.controller_stats
        assert st["n_params"] == p and np.shape(st["theta_final"]) == (3, p)
        assert np.shape(st["theta_log"])[1:] == (3, p)


def test_model_prior_is_the_zero_order_hold_discretization():
    arm = linear_joint()
    a, b0 = model_prior(arm, np.zeros(1), TS, "voltage")
    m = arm.actuators[0].motor
    N = 100.0
    J = arm.mass_matrix(np.zeros(1))[0, 0] + N**2 * m.Jm
    beta = (N**2 * (m.Bm + m.Kt * m.Ke / m.R) + 0.3) / J
    alpha = N * m.Kt / (m.R * J)
    sys = tuple(np.array([[v]]) for v in (-beta, alpha, 1.0, 0.0))
    Ad, Bd, *_ = cont2discrete(sys, TS, method="zoh")
    assert a[0] == pytest.approx(Ad[0, 0], rel=1e-12)
    assert b0[0] == pytest.approx(Bd[0, 0], rel=1e-12)


def test_identifies_a_linear_joint_exactly_and_tracks_deadbeat():
    """Control 2 started from a wrong b0 (x3) and a = 1 identifies the exact a, b0 (and
    h = 0); once it has, the velocity meets its reference qd'(k) one sample later (the
    deadbeat D = 1) and the position error decays as (1 - c)^k."""
    arm = linear_joint()
    a, b0 = model_prior(arm, np.zeros(1), TS, "voltage")
    ctrl = MRAC(subsystem=2, c=0.5, b0=3 * b0, model=arm, Ts=TS)
    ref = tr.Sinusoid(amplitude=[0.05], omega=[6.0])
    sc = ab.Scenario(
        robot=arm, controller=ctrl, reference=ref, duration=1.0, Ts=TS,
        plant=PlantOptions(substeps=4), sensors=ab.Sensors.ideal(),
    )  # fmt: skip
    res = ab.simulate(sc)
    assert not res.saturated.any()
    th = np.asarray(res.controller_stats["theta_final"])[0]
    # closed-loop data excite less than test_rls's open-loop ones: 1e-5, not 1e-6
    np.testing.assert_allclose(th[:2], [b0[0], a[0]], rtol=1e-5)  # r1 = a for d1 = 0
    assert abs(th[2]) < 1e-5 * a[0]
    # deadbeat: qd(k+1) = qr'(k+1) + (c / T) (qr(k) - q(k)), to the RK4 error
    k = np.arange(200, res.t.size - 1)
    want = res.qd_ref[k] + TS * res.qdd_ref[k] + 0.5 / TS * (res.q_ref[k] - res.q[k])
    np.testing.assert_allclose(res.qd[k + 1], want, atol=1e-6 * np.abs(want).max())
    assert np.abs(res.e[200:]).max() < 1e-5


def test_position_error_decays_as_one_minus_c():
    """Regulation from an offset on the linear joint with the exact model: the velocity
    is deadbeat, so e(k+1) = e(k) - T (q'(k) + q'(k+1)) / 2 with q'(k+1) = (c / T) e(k):
    e(k+1) = (1 - c/2) e(k) - (c/2) e(k-1), the trapezoid of a piecewise-linear velocity."""
    arm = linear_joint()
    c = 0.4
    ctrl = MRAC(subsystem=2, c=c, model=arm, Ts=TS, lam=1.0)
    sc = ab.Scenario(
        robot=arm, controller=ctrl, reference=tr.Constant([0.0]), duration=0.1, Ts=TS,
        q0=[2e-4], plant=PlantOptions(substeps=8), sensors=ab.Sensors.ideal(),
    )  # fmt: skip
    res = ab.simulate(sc)
    e = res.e[:, 0]
    assert not res.saturated.any()
    pred = e[1:-1] * (1 - c / 2) - (c / 2) * e[:-2]
    # the velocity within a sample is exponential, not linear: a small, bounded mismatch
    np.testing.assert_allclose(e[2:12], pred[:10], atol=2e-3 * abs(e[0]))
    assert abs(e[40]) < 1e-6 * abs(e[0])


@pytest.mark.parametrize("subsystem", [1, 2, 3])
def test_every_control_survives_the_grasp_and_the_power_failure(subsystem):
    arm = robots.load("stanford")
    ref = tr.Quintic([0.0, 1.2, 0.5], [1.0, 1.8, 0.8], T=1.0)
    i = 5.4 * 0.01 / 6
    events = (
        Payload(t=0.4, mass=5.4, com=(0.0, 0.0, 0.05), inertia=((i, 0, 0), (0, i, 0), (0, 0, i))),
        PowerFailure(t=0.7, samples=4),
    )
    res = ab.simulate(
        ab.Scenario(
            robot=arm, controller=stanford_thesis.mrac(subsystem, model=arm), reference=ref,
            duration=1.3, Ts=TS, sensors=ab.Sensors.ideal(), events=events,
        )
    )  # fmt: skip
    assert np.all(np.isfinite(res.q))
    after = res.t >= 0.7
    assert 1e-6 < np.abs(res.e[after]).max() < 0.02  # the failure shows, and is bounded
    assert np.abs(res.e[-1]).max() < 1e-4  # and recovered
    assert np.all(res.command[(res.t >= 0.7) & (res.t < 0.71)] == 0.0)


def test_validation_names_the_field():
    for kw, field in (
        (dict(subsystem=4), "subsystem"),
        (dict(c=2.5), "c"),
        (dict(c=-0.1), "c"),
        (dict(d1=1.0), "d1"),
        (dict(lam=1.2), "lam"),
        (dict(F0=0.0), "F0"),
    ):
        with pytest.raises(ValidationError) as e:
            MRAC(**kw)
        assert e.value.field == field
    with pytest.raises(ValidationError) as e:
        MRAC(model=robots.load("planar-2link"))  # voltage output needs motors
    assert e.value.field == "output_kind"
    MRAC(model=robots.load("planar-2link"), output_kind="torque")  # a torque law is fine


def test_without_a_model_it_still_tracks():
    """No model: b0 starts at 0.01 and a at 1; torque output on an arm without motors."""
    arm = robots.load("planar-2link")
    ctrl = MRAC(subsystem=3, output_kind="torque", Ts=1e-3)
    ref = tr.Quintic([0.0, 0.0], [0.3, -0.2], T=1.0)
    res = ab.simulate(ab.Scenario(robot=arm, controller=ctrl, reference=ref, duration=1.5,
                                  sensors=ab.Sensors.ideal()))  # fmt: skip
    assert np.abs(res.e[res.t > 0.5]).max() < 5e-3  # of a 0.3 rad move


def test_loads_from_a_scenario_file(tmp_path):
    assert "mrac" in names()
    p = tmp_path / "m.toml"
    p.write_text(
        textwrap.dedent(
            """
            duration = 0.1
            Ts = 0.0025
            [robot]
            name = "stanford"
            [reference]
            kind = "quintic"
            q0 = [0.0, 1.2, 0.5]
            qf = [0.2, 1.3, 0.6]
            T = 0.1
            [[controllers]]
            name = "mrac"
            label = "control 1"
            subsystem = 1
            c = 0.4
            [[controllers]]
            name = "mrac"
            label = "control 3, no model"
            model = false
            gains = { subsystem = 3, u_min = -30.0, u_max = 30.0 }
            """
        )
    )
    ss = sf.load_file(p)
    (l1, s1), (l3, s3) = ss.items()
    assert (l1, l3) == ("control 1", "control 3, no model")
    assert s1.controller.subsystem == 1 and s1.controller.model is not None
    np.testing.assert_allclose(s1.controller.c, 0.4)
    assert s3.controller.model is None and s3.controller.output == "voltage"
    for _, sc in ss.items():
        res = ab.simulate(sc)
        assert np.all(np.isfinite(res.q))
    assert math.isclose(s1.controller.Ts, 0.0025)
