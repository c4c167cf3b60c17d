"""Computed torque's outer-loop integral with clamping anti-windup: a step the SCORBOT's
shoulder motor cannot follow at once saturates the drive (ideal sensing); without
anti-windup the integral winds up and the arm overshoots by most of the step, with it the
overshoot stays small; where nothing saturates the two laws are the same law."""

from __future__ import annotations

import numpy as np

import armbench as ab
from armbench.control import get
from armbench.model import robots
from armbench.motion import trajectory as tr

ARM = robots.load("scorbot-er-v-plus")
Q0 = np.array([0.0, 0.3, -0.5])


def _run(step: float, aw: bool) -> ab.Result:
    ct = get("computed-torque")(ARM, Kp=400.0, Kd=40.0, Ki=3000.0, anti_windup=aw)
    ref = tr.Step(Q0, Q0 + np.array([0.0, step, 0.0]), 0.1)
    # ideal sensing: encoder-difference velocity times Kd = 40 spikes into the limit by itself
    sc = ab.Scenario(robot=ARM, controller=ct, reference=ref, duration=3.0, q0=Q0,
                     sensors=ab.Sensors.ideal())  # fmt: skip
    return ab.simulate(sc)


def test_a_saturating_step_does_not_wind_up():
    on, off = _run(0.8, True), _run(0.8, False)
    e_on, e_off = (r.q_ref[:, 1] - r.q[:, 1] for r in (on, off))
    assert np.mean(off.saturated[:, 1]) > 0.3  # the motor is at its limit for a while
    assert -e_off.min() > 0.5  # wound up: overshoots by most of the 0.8 rad step
    assert -e_on.min() < 0.1 and abs(e_on[-1]) < 1e-3  # and still integrates to the target


def test_without_saturation_anti_windup_changes_nothing():
    on, off = _run(0.01, True), _run(0.01, False)
    assert not off.saturated.any()
    np.testing.assert_array_equal(on.command, off.command)
