"""The study "textbook" against the numbers the chapter prints
(the textbook chapter "Robotics Unit 3: Control of manipulators", Examples 8.1, 8.3, 8.4), each at
its printed
precision (half a unit of the last printed digit), and against closed forms, python-control
and an ODE solver where the text gives no number."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from armbench import studies
from armbench.studies import textbook as tb


def _printed(value: float, printed: float, decimals: int) -> None:
    """``value`` rounds to the printed figure: within half a unit of its last digit."""
    assert abs(value - printed) <= 0.5 * 10.0**-decimals + 1e-12, (value, printed)


# --------------------------------------------------------------------------- Example 8.1


def test_example_8_1_printed_values():
    r = tb.example_8_1()
    _printed(r["wn"], 3.16, 2)  # (8.118)
    _printed(r["zeta"], 0.316, 3)  # (8.120)
    _printed(r["response_amplitude"], 0.2108, 4)  # (8.126)
    _printed(r["phase_deg"], 71.57, 2)
    _printed(r["steady_state"], 0.2, 1)
    _printed(r["decay_rate"], 1.0, 0)  # e^{-t}
    _printed(r["wd"], 3.0, 0)  # sin(3 t + ...)
    # beyond the printed digits: the closed forms sqrt(k/J), B / (2 sqrt(J k))
    assert r["wn"] == pytest.approx(math.sqrt(10.0), rel=1e-9)
    assert r["zeta"] == pytest.approx(2.0 / (2.0 * math.sqrt(10.0)), rel=1e-9)
    np.testing.assert_allclose(sorted(r["poles"], key=lambda p: p.imag), [-1 - 3j, -1 + 3j])
    assert r["B_critical"] == pytest.approx(2 * math.sqrt(10))  # (8.121)


def test_example_8_1_response_is_the_systems_step_response():
    r = tb.example_8_1()
    t = np.linspace(0, 8, 801)
    y = 2.0 * control.step_response(r["sys"], t).outputs.ravel()
    np.testing.assert_allclose(r["response"](t), y, atol=1e-9)
    np.testing.assert_allclose(tb.book_response_8_1(t), y, atol=2e-4)  # rounded coefficients
    mp = math.exp(-r["zeta"] * math.pi / math.sqrt(1 - r["zeta"] ** 2))
    assert r["step"]["overshoot"] == pytest.approx(mp, abs=1e-4)


# --------------------------------------------------------------------------- Example 8.3


def test_example_8_3_printed_values():
    r = tb.example_8_3(simulate=False)
    # (8.137): s^2 + 8.2 s + 40 from the motor's joint model with the loops closed
    np.testing.assert_allclose(r["characteristic"], [1.0, 8.2, 40.0], rtol=1e-12)
    _printed(r["wn"], 6.32, 2)  # (8.138)
    _printed(r["zeta"], 0.648, 3)  # (8.139)
    _printed(r["Kb_V_per_krpm"], 10.5, 1)  # (8.134): 0.1 V s/rad = 10.5 V/1000 rpm
    _printed(r["Ktach_V_per_krpm"], 20.94, 2)  # 0.2 V s/rad = 20.94 V/1000 rpm
    assert r["wn"] == pytest.approx(math.sqrt(40.0), rel=1e-9)
    assert r["zeta"] == pytest.approx(8.2 / (2 * math.sqrt(40.0)), rel=1e-9)
    for s in (1j, 3 + 2j, 10j):  # the joint model + feedback is the closed form (8.136)
        assert complex(r["sys_from_joint_model"](s)) == pytest.approx(complex(r["sys"](s)))
    assert r["dc_gain_from_joint_model"] == pytest.approx(1.0)
    assert r["step"]["steady_state"] == pytest.approx(math.pi / 4)
    # Routh for s^3 + (8.2 + 40 Kd) s^2 + 40 Kp s + 40 Ki
    np.testing.assert_allclose(r["pid_characteristic"], [1.0, 9.0, 1200.0, 1200.0])
    assert r["pid_routh_stable"]


def test_example_8_3_what_the_text_states():
    r = tb.example_8_3(t_final=8.0)
    p_only, pid, pd = r["p_only"], r["pid"], r["pd"]
    # P only: overshoot and a steady-state error from the gravity load, at its fixed point
    assert p_only["overshoot"] > 0.1
    assert abs(p_only["error_final"] - p_only["error_analytic"]) < 1e-6
    assert 40.0 * 30.0 * p_only["error_analytic"] == pytest.approx(
        9.8 * math.sin(math.pi / 4 - p_only["error_analytic"]), rel=1e-12
    )
    # the larger Kd, the smaller the overshoot; the error does not vary with Kd
    assert p_only["overshoot"] > pd[0.01]["overshoot"] > pd[0.02]["overshoot"]
    for v in pd.values():
        assert abs(v["error_final"] - p_only["error_analytic"]) < 1e-6
    # the integral term removes it
    assert abs(pid["error_final"]) < 1e-4 < p_only["error_analytic"]


def test_example_8_3_simulation_matches_the_linear_loop_without_gravity():
    t = np.linspace(0, 3, 301)
    kp, kd, ki = 5.0, 0.1, 4.0
    sim = tb.simulate_example_8_3(kp, kd, ki, t_final=3.0, n_points=301, params={"gravity": 0.0})
    lin = tb.example_8_3_closed_loop(kp, kd, ki)
    y = math.pi / 4 * control.step_response(lin, t).outputs.ravel()
    np.testing.assert_allclose(sim["theta"], y, atol=1e-7)
    np.testing.assert_allclose(lin.den[0][0], [1.0, 8.2 + 40 * kd, 40 * kp, 40 * ki])
    sim0 = tb.simulate_example_8_3(30.0, t_final=8.0, n_points=11, params={"gravity": 0.0})
    assert abs(sim0["error_final"]) < 1e-8  # type 1 loop: no error without the load


# --------------------------------------------------------------------------- Example 8.4


def test_example_8_4_formulas_model_and_error_dynamics():
    r = tb.example_8_4(duration=0.6)
    assert r["I"] == pytest.approx(4.0 / 3.0, abs=1e-12)  # (8.144), m = m_L = l = 1
    assert r["I_model"] == pytest.approx(r["I"], abs=1e-12)
    assert r["gravity_amplitude"] == pytest.approx(14.7, abs=1e-12)  # (8.142), g = 9.8
    assert r["gravity_model"] == pytest.approx(14.7, abs=1e-12)
    assert (r["Kp"], r["Kv"]) == pytest.approx((400.0 / 3.0, 80.0 / 3.0))
    # (8.143) I e'' + Kv e' + Kp e = 0 holds on the simulated arm up to the 0.1 ms sampling
    # (measured 1.6e-5 rad on a 0.05 rad start, 3.7e-2 rad at t = 0.1 s)
    assert r["max_deviation"] < 5e-5
    e = r["result"].e[:, 0]
    assert e[0] == pytest.approx(0.05) and abs(e[-1]) < 1e-3


# --------------------------------------------------------------------------- the study


def test_the_study_is_registered_and_tabulates_the_printed_values():
    assert "textbook" in studies.names()
    s = studies.run("textbook", short=True)
    t = s.table("Printed values beside ours")
    assert t["columns"] == ["Example", "Quantity", "Textbook", "armbench", "armbench - textbook"]
    rows = {(r[0], r[1]): r for r in t["rows"]}
    assert rows["8.1", "natural frequency wn (8.118) [rad/s]"][2:4] == [
        3.16,
        pytest.approx(3.1623, abs=1e-4),
    ]
    assert rows["8.3", "damping ratio zeta (8.139)"][2] == 0.648
    for row in t["rows"]:
        assert row[4] == pytest.approx(row[3] - row[2])
        assert abs(row[4]) <= 0.03 * max(1.0, abs(row[2]))  # every number agrees
    assert {r[0] for r in t["rows"]} == {"8.1", "8.3", "8.4"}
    assert list(s.results) == ["Example 8.4 (computed torque, 8.146)"]
    stated = s.table("Example 8.3")
    assert [r[0] for r in stated["rows"]] == ["P", "PD, Kd = 0.01", "PD, Kd = 0.02", "PID"]
    assert "8.4" in s.notes and "Routh stable: True" in s.notes
