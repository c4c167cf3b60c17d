"""The planar 2-link study (the thesis "Control of a robot manipulator", chapter 4) in a short
variant, and the thesis's qualitative findings as they hold (or not) here; the numbers
are discussed in docs/controllers.md."""

from __future__ import annotations

import numpy as np
import pytest

from armbench import studies
from armbench.model import robots
from armbench.studies.planar2link import CONTROLLERS
from armbench.util.errors import ValidationError


@pytest.fixture(scope="module")
def on_reference():
    return studies.run("planar-2link", duration=6.0)


@pytest.fixture(scope="module")
def from_rest():
    # the arm at rest at q = 0: joint 2 starts 1 rad off its reference cos t
    return studies.run("planar-2link", duration=6.0, q0=(0.0, 0.0))


def window_max(res, t0, t1):
    sel = (res.t >= t0) & (res.t <= t1)
    return np.abs(res.e[sel]).max(axis=0)


def test_registry_and_outputs(on_reference):
    assert "planar-2link" in studies.names()
    r = on_reference
    assert r.controllers == list(CONTROLLERS)
    for res in r.results.values():
        assert res.t[-1] == pytest.approx(6.0)
        np.testing.assert_allclose(res.disturbance[-1], [-1.0, -1.0])  # tau_d = 1 N m
    assert set(r.metrics) == set(CONTROLLERS)
    text = r.metrics_text()
    assert "pid-ct" in text and "rms" in text
    fig = r.figure()
    assert len(fig.axes) == 4
    with pytest.raises(ValidationError) as ei:
        studies.run("planar-2link", controllers=["lqr"])
    assert ei.value.field == "controllers"
    with pytest.raises(ValidationError):
        studies.run("no-such-study")


@pytest.mark.parametrize(("label", "Ki"), [("pd-ct", 0.0), ("pid-ct", 500.0)])
def test_computed_torque_error_follows_the_linear_error_dynamics(on_reference, label, Ki):
    """With the exact model, computed torque (III.14), (III.32) turns the arm into the
    linear error dynamics e'' + Kv e' + Kp e + Ki int(e) = M(q)^-1 tau_d per joint
    (tau_d = 1 N m opposing both joints; thesis III.1). That ODE, integrated by scipy with
    Pinocchio's M along the run, predicts the error and so the study's metrics; what is
    left is the 1 ms sample-and-hold of the real loop (well under 2 % here)."""
    from scipy import signal

    arm = robots.load("planar-2link")
    res, m = on_reference.results[label], on_reference.metrics[label]
    assert not np.any(arm.reflected_inertia)  # no rotor terms: M is the whole inertia
    f = np.array([np.linalg.solve(arm.mass_matrix(q), np.ones(2)) for q in res.q])
    Kp, Kv = 100.0, 20.0  # the study's defaults
    # state (int e, e, e')
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-Ki, -Kp, -Kv]])
    lti = signal.StateSpace(A, [[0.0], [0.0], [1.0]], [[0.0, 1.0, 0.0]], [[0.0]])
    e_lin = np.column_stack([signal.lsim(lti, f[:, j], res.t, X0=np.zeros(3))[1] for j in range(2)])
    scale = np.abs(e_lin).max(axis=0)
    assert np.all(np.abs(res.e - e_lin).max(axis=0) < 0.02 * scale)
    np.testing.assert_allclose(m["rms"], np.sqrt(np.mean(e_lin**2, axis=0)), rtol=0.01)
    np.testing.assert_allclose(m["max_abs"], scale, rtol=0.02)
    assert np.all(np.abs(m["final"] - np.abs(e_lin[-1])) < 0.02 * scale)


def test_pid_beats_pd_computed_torque(on_reference):
    """Thesis 4.5/4.6.2: PID computed torque tracks better than PD under the 1 N m
    disturbance (PD keeps an offset of order M^-1 tau_d / Kp, the integral removes its
    mean)."""
    m = on_reference.metrics
    assert np.all(m["pid-ct"]["rms"] < 0.3 * m["pd-ct"]["rms"])
    assert np.all(m["pid-ct"]["late_max"] < 0.3 * m["pd-ct"]["late_max"])
    # PD's error is the disturbance offset: about tau_d / (Kp m_eff), mm to cm here
    assert 5e-3 < m["pd-ct"]["late_max"].max() < 5e-2


def test_on_the_reference_pid_is_not_best_overall(on_reference):
    """Started on the reference, the adaptive laws (from 0.7x masses) do not show the
    thesis's large transient; Slotine-Li ends with a smaller error than PID on both
    joints, adaptive computed torque beats PID on the elbow but not on the shoulder."""
    m = on_reference.metrics
    assert np.all(m["slotine-li"]["rms"] < m["pid-ct"]["rms"])
    assert m["adaptive-ct"]["rms"][1] < m["pid-ct"]["rms"][1]
    assert m["adaptive-ct"]["rms"][0] > m["pid-ct"]["rms"][0]
    assert m["adaptive-ct"]["max_abs"].max() < 0.01  # no large transient


def test_from_rest_adaptive_transient_dies_out_and_pid_is_best_after_it(from_rest):
    """Thesis 4.5: the adaptive controller's large early error (tenths of a rad on the
    elbow) decays; after the transient PID computed torque has the smallest error of the
    thesis's three controllers. (Here the shoulder's smaller adaptive error does not decay
    within the run: the transient drove the mass estimates far off, see the docs.)"""
    res = from_rest.results
    act_early = window_max(res["adaptive-ct"], 1.0, 3.0)
    act_late = window_max(res["adaptive-ct"], 5.0, 6.0)
    assert act_early[1] > 0.3  # rad, the elbow
    assert act_late[1] < 0.3 * act_early[1]
    pid_late = window_max(res["pid-ct"], 4.0, 6.0)
    for other in ("pd-ct", "adaptive-ct"):
        assert np.all(pid_late < window_max(res[other], 4.0, 6.0))
    # the adaptive estimates are driven far from the truth by that transient
    masses = np.array(from_rest.notes["adaptive-ct.masses_final"])
    assert masses.max() > 2.0
