"""Two-level control (PUMA 560 supervisor + servo): set-points, rates and tracking."""

from __future__ import annotations

import numpy as np
import pytest

import armbench as ab
from armbench.control import Measurement, Reference, SimContext
from armbench.control.pd import PD
from armbench.control.two_level import TwoLevel
from armbench.motion.trajectory import Quintic
from armbench.util.errors import ValidationError

TS = 0.028 / 32  # the PUMA servo period, 0.875 ms


def _run(ctrl, duration=0.6):
    robot = ab.robots.load("one-link")
    ref = Quintic(q0=[0.0], qf=[1.0], T=0.5)
    sc = ab.Scenario(
        robot=robot, controller=ctrl, reference=ref, duration=duration, sensors=ab.Sensors.ideal()
    )
    return ab.simulate(sc)


def _drive(ctrl, ref, duration):
    """Step ``ctrl`` on the reference sampled at its period (the measurement is the
    reference itself; only the supervisor's set-points are looked at). Returns the state."""
    t = np.arange(int(round(duration / TS)) + 1) * TS
    q, qd, qdd = ref.evaluate(t)
    ctx = SimContext(n=1, Ts=TS, q0=q[0], qd0=qd[0], t=t, ref_q=q, ref_qd=qd, ref_qdd=qdd)
    st = ctrl.init_state(ctx)
    for k in range(t.size):
        y = Measurement(q[k].copy(), qd[k].copy(), qdd[k].copy())
        ctrl.step(st, t[k], y, Reference(q[k], qd[k], qdd[k], k=k))
    return st


def test_setpoints_hit_the_reference_at_supervisor_samples_and_are_linear_between():
    servo = PD(Kp=400.0, Kd=40.0, Ts=TS)
    ctrl = TwoLevel.puma560(servo)
    assert ctrl.supervisor_period == pytest.approx(0.028)
    ref = Quintic(q0=[0.0], qf=[1.0], T=0.5)
    sp = ctrl.setpoints(_drive(ctrl, ref, 0.3))[:, 0]
    t = np.arange(sp.size) * TS
    q_ref = ref.evaluate(t)[0][:, 0]
    # at the supervisor instants the set-point is the reference there
    np.testing.assert_allclose(sp[::32], q_ref[::32], atol=1e-12)
    # in between, equal steps: linear interpolation in 32 increments
    seg = sp[32:64]
    np.testing.assert_allclose(np.diff(seg), (sp[64] - sp[32]) / 32, rtol=1e-9, atol=1e-15)


def test_one_increment_is_the_servo_on_sampled_reference():
    direct = _run(PD(Kp=400.0, Kd=40.0, Ts=TS))
    staged = _run(TwoLevel(PD(Kp=400.0, Kd=40.0, Ts=TS), increments=1))
    # same set-point positions; only the set-point velocity differs (a finite difference
    # over one sample instead of the exact one), so the runs agree closely
    assert np.abs(staged.q - direct.q).max() < 2e-3


def _setpoints(inc):
    ref = Quintic(q0=[0.0], qf=[1.0], T=0.5)
    ctrl = TwoLevel(PD(Kp=400.0, Kd=40.0, Ts=TS), increments=inc)
    sp = ctrl.setpoints(_drive(ctrl, ref, 0.5))[:, 0]
    return sp - ref.evaluate(np.arange(sp.size) * TS)[0][:, 0]


def test_interpolation_error_grows_with_the_supervisor_period_squared():
    # linear interpolation of a smooth path between samples T apart errs by O(T^2)
    e8, e64 = np.abs(_setpoints(8)).max(), np.abs(_setpoints(64)).max()
    assert 30 < e64 / e8 < 100  # (64 / 8)^2 = 64


def test_period_and_output_are_the_servos():
    ctrl = TwoLevel(PD(Kp=1.0, Kd=1.0, Ts=TS, output_kind="voltage"), increments=8)
    assert ctrl.Ts == TS and ctrl.output == "voltage"
    with pytest.raises(TypeError):
        TwoLevel(PD(Kp=1.0, Kd=1.0, Ts=TS), Ts=1e-3)  # not a parameter of the wrapper


def test_bad_parameters_are_refused():
    with pytest.raises(ValidationError, match="increments"):
        TwoLevel(PD(Kp=1.0, Kd=1.0, Ts=TS), increments=0)
    with pytest.raises(ValidationError, match="servo.Ts"):
        TwoLevel.puma560(PD(Kp=1.0, Kd=1.0, Ts=1e-3))


def test_compiled_two_level_is_the_python_one_and_the_law_written_out():
    """Around a compiled servo the wrapper is one compiled kernel; around a Python servo
    (the same PD written in Python) it runs on the Python path; both give the same run,
    and the logged commands are the PD law on the interpolated set-point."""
    from dataclasses import dataclass
    from typing import Any

    from armbench.control.base import Controller

    @dataclass(frozen=True, eq=False)
    class PythonPD(Controller):
        Kp: Any = 400.0
        Kd: Any = 40.0

        def step(self, state, t, y, r):
            return self.Kp * (r.q - y.q) + self.Kd * (r.qd - y.qd)

    fused = TwoLevel(PD(Kp=400.0, Kd=40.0, Ts=TS), increments=8)
    python = TwoLevel(PythonPD(Ts=TS), increments=8)
    assert fused.fused and not python.fused
    a, b = _run(fused, 0.3), _run(python, 0.3)
    assert fused.compiled_step(fused.init_state(_ctx_of(a))) is not None
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.command, b.command, rtol=1e-12, atol=1e-9)
    # the command at sample k: Kp (sp - q_meas) + Kd (slope - qd), sp interpolated
    # between the reference at the supervisor samples 8 apart
    k = np.arange(a.t.size - 1)
    i, base = k % 8, k - k % 8
    ref = Quintic(q0=[0.0], qf=[1.0], T=0.5)  # _run's; the goal may lie past the run's end
    start = ref.evaluate(base * TS)[0][:, 0]
    goal = ref.evaluate((base + 8) * TS)[0][:, 0]
    sp = start + (goal - start) * i / 8
    slope = (goal - start) / (8 * TS)
    want = 400.0 * (sp - a.q_meas[k, 0]) + 40.0 * (slope - a.qd[k, 0])
    np.testing.assert_allclose(a.command[k, 0], want, rtol=1e-9, atol=1e-9)


def _ctx_of(res):
    n = res.q.shape[1]
    return SimContext(
        n=n, Ts=TS, q0=res.q[0], qd0=res.qd[0], t=res.t, ref_q=res.q_ref, ref_qd=res.qd_ref,
        ref_qdd=res.qdd_ref,
    )  # fmt: skip
