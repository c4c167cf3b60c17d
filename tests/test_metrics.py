"""Tests of armbench.analysis.metrics against hand computations, closed forms and python-control."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from scipy.optimize import brentq

from armbench.analysis import metrics as m
from armbench.util.errors import ValidationError

# --------------------------------------------------------------------------- RMS, RSD, IA

O3 = np.array([1.0, 2.0, 3.0])
P3 = np.array([1.0, 2.0, 4.0])


def test_rms_rsd_ia_hand_computed():
    # o - p = [0, 0, -1]  ->  sum (o - p)^2 = 1
    # RMS = sqrt(1 / 3)
    # RSD = sqrt(1 / (1 + 4 + 9)) = sqrt(1 / 14)
    # o_m = 2, o' = [-1, 0, 1], p' = p - o_m = [-1, 0, 2]
    # (|p'| + |o'|)^2 = [4, 0, 9] -> 13, IA = 1 - 1/13 = 12/13
    # (the paper's printed minus sign would give (|o'| - |p'|)^2 = [0, 0, 1] -> IA = 0)
    assert m.rms(O3, P3) == pytest.approx(math.sqrt(1 / 3), abs=1e-12)
    assert m.rsd(O3, P3) == pytest.approx(math.sqrt(1 / 14), abs=1e-12)
    assert m.ia(O3, P3) == pytest.approx(12 / 13, abs=1e-12)
    assert isinstance(m.rms(O3, P3), float)
    assert isinstance(m.ia(O3, P3), float)


def test_second_hand_example():
    # o = [0, 2, 4, 6], p = [1, 2, 3, 8]: o - p = [-1, 0, 1, -2], sum sq = 6
    # RMS = sqrt(6/4); RSD = sqrt(6 / (0 + 4 + 16 + 36)) = sqrt(6/56)
    # o_m = 3: o' = [-3, -1, 1, 3], p' = [-2, -1, 0, 5]
    # (|p'| + |o'|)^2 = [25, 4, 1, 64] -> 94, IA = 1 - 6/94 = 88/94
    o = [0.0, 2.0, 4.0, 6.0]
    p = [1.0, 2.0, 3.0, 8.0]
    assert m.rms(o, p) == pytest.approx(math.sqrt(1.5), abs=1e-12)
    assert m.rsd(o, p) == pytest.approx(math.sqrt(6 / 56), abs=1e-12)
    assert m.ia(o, p) == pytest.approx(88 / 94, abs=1e-12)


def test_ia_perfect_match_and_less_than_one():
    rng = np.random.default_rng(0)
    o = rng.normal(size=50)
    assert m.ia(o, o) == 1.0
    assert m.rms(o, o) == 0.0
    assert m.rsd(o, o) == 0.0
    assert m.ia(o, o + 1e-3 * rng.normal(size=50)) < 1.0


def test_ia_bounded_and_invariances_on_random_data():
    rng = np.random.default_rng(1)
    for _ in range(200):
        n = int(rng.integers(2, 30))
        o = rng.normal(size=n) * rng.uniform(0.1, 10)
        p = rng.normal(size=n) * rng.uniform(0.1, 10) + rng.normal()
        d = m.ia(o, p)
        assert 0.0 <= d <= 1.0
        # common affine change of both series leaves IA unchanged (also a sign flip)
        a, b = rng.uniform(-5, 5), rng.normal()
        assert m.ia(a * o + b, a * p + b) == pytest.approx(d, abs=1e-10)
    # a prediction that is the reference's sign-flipped mirror about o_m scores 0
    o = np.array([1.0, 2.0, 3.0])
    assert m.ia(o, 4.0 - o) == pytest.approx(0.0, abs=1e-12)


def test_ia_is_not_symmetric_in_o_and_p():
    # o_m is the mean of the observations only (Willmott), not of both series
    o = np.array([0.0, 0.0, 3.0])
    p = np.array([0.0, 1.0, 1.0])
    # o_m = 1: o' = [-1, -1, 2], p' = [-1, 0, 0] -> (|p'|+|o'|)^2 = [4, 1, 4] = 9, num = 5
    assert m.ia(o, p) == pytest.approx(1 - 5 / 9, abs=1e-12)
    # p_m = 2/3: p - p_m = [-2/3, 1/3, 1/3], o - p_m = [-2/3, -2/3, 7/3]
    # (|.|+|.|)^2 = [16/9, 1, 64/9] = 89/9 -> IA = 1 - 45/89
    assert m.ia(p, o) == pytest.approx(1 - 45 / 89, abs=1e-12)


def test_constant_reference():
    o = np.full(5, 0.1)
    assert m.ia(o, o.copy()) == 1.0
    assert m.ia(o, o + np.array([0, 0, 1e-9, 0, 0])) == 0.0
    assert m.ia(o, np.linspace(0, 1, 5)) == 0.0
    z = np.zeros(4)
    assert m.rsd(z, z) == 0.0
    assert m.rsd(z, z + 1.0) == math.inf


def test_per_joint_2d_shapes_match_columns():
    rng = np.random.default_rng(2)
    o = rng.normal(size=(40, 3))
    p = o + 0.1 * rng.normal(size=(40, 3))
    for f in (m.rms, m.rsd, m.ia):
        r = f(o, p)
        assert isinstance(r, np.ndarray) and r.shape == (3,)
        for j in range(3):
            assert r[j] == pytest.approx(f(o[:, j], p[:, j]), abs=1e-14)
    r = m.max_abs(o - p)
    assert r.shape == (3,)
    np.testing.assert_allclose(r, np.abs(o - p).max(axis=0), rtol=0, atol=0)
    assert m.max_abs([1.0, -3.5, 2.0]) == 3.5


def test_tracking_table():
    o = np.column_stack([O3, [0.0, 1.0, 2.0]])
    p = np.column_stack([P3, [0.0, 1.0, 2.0]])
    tab = m.tracking_table(o, p)
    assert set(tab) == {"rms", "rsd", "ia", "max_abs"}
    np.testing.assert_allclose(tab["rms"], [math.sqrt(1 / 3), 0.0], atol=1e-12)
    np.testing.assert_allclose(tab["rsd"], [math.sqrt(1 / 14), 0.0], atol=1e-12)
    np.testing.assert_allclose(tab["ia"], [12 / 13, 1.0], atol=1e-12)
    np.testing.assert_allclose(tab["max_abs"], [1.0, 0.0], atol=0)
    one = m.tracking_table(O3, P3)
    assert one["ia"].shape == (1,) and one["ia"][0] == pytest.approx(12 / 13, abs=1e-12)


# --------------------------------------------------------------------------- integrals


def test_error_integrals_closed_forms():
    n = 1000  # intervals
    h = 1.0 / n
    t = np.linspace(0.0, 1.0, n + 1)
    e = t.copy()
    # IAE of a linear integrand is exact under the trapezoidal rule
    assert m.iae(t, e) == pytest.approx(0.5, abs=1e-12)
    # trapezoid of t^2 on [0, 1] with n equal intervals is exactly 1/3 + h^2/6
    assert m.ise(t, e) == pytest.approx(1 / 3 + h**2 / 6, abs=1e-12)
    assert m.itae(t, e) == pytest.approx(1 / 3 + h**2 / 6, abs=1e-12)
    assert abs(m.ise(t, e) - 1 / 3) < 1e-6
    # |e| is used: a negative error gives the same IAE / ITAE
    assert m.iae(t, -e) == pytest.approx(0.5, abs=1e-12)
    assert m.itae(t, -e) == pytest.approx(m.itae(t, e), abs=1e-15)


def test_itae_measures_time_from_first_sample():
    t = np.linspace(0.0, 1.0, 2001)
    e = np.exp(-3 * t)
    # int_0^1 t exp(-3t) dt = (1 - 4 exp(-3)) / 9
    exact = (1 - 4 * math.exp(-3)) / 9
    assert m.itae(t, e) == pytest.approx(exact, rel=1e-6)
    assert m.itae(t + 5.0, e) == pytest.approx(m.itae(t, e), abs=1e-12)
    # IAE = (1 - exp(-3)) / 3
    assert m.iae(t + 5.0, e) == pytest.approx((1 - math.exp(-3)) / 3, rel=1e-6)


def test_integrals_nonuniform_grid_and_2d():
    rng = np.random.default_rng(3)
    t = np.sort(np.concatenate([[0.0, 2.0], rng.uniform(0, 2, 300)]))
    e = np.column_stack([3 * t - 1, np.full_like(t, 2.0)])
    # column 0: int_0^2 |3t - 1| dt = 1/6 + (5^2)/6 = 13/3; trapezoid errs only at the kink
    r = m.iae(t, e)
    assert r.shape == (2,)
    assert r[0] == pytest.approx(13 / 3, abs=1e-3)
    assert r[1] == pytest.approx(4.0, abs=1e-12)
    assert m.ise(t, e)[1] == pytest.approx(8.0, abs=1e-12)
    # int_0^2 t * 2 dt = 4
    assert m.itae(t, e)[1] == pytest.approx(4.0, abs=1e-12)


def test_control_effort_and_energy():
    t = np.linspace(0.0, 1.0, 10001)
    u = np.sin(2 * np.pi * t)
    # int sin^2 over a period = 1/2
    assert m.control_effort(t, u) == pytest.approx(0.5, abs=1e-9)
    V = np.full_like(t, 2.0)
    i = np.sin(2 * np.pi * t)
    assert m.electrical_energy(t, V, i) == pytest.approx(0.0, abs=1e-12)
    # only positive power: 2 * int_0^0.5 sin(2 pi t) dt = 2 / pi
    assert m.electrical_energy(t, V, i, regenerative=False) == pytest.approx(2 / np.pi, abs=1e-7)
    # 2-D: per joint, V*i = 6 t on joint 1 -> 3
    V2 = np.column_stack([V, np.full_like(t, 3.0)])
    i2 = np.column_stack([i, 2 * t])
    r = m.electrical_energy(t, V2, i2, regenerative=False)
    np.testing.assert_allclose(r, [2 / np.pi, 3.0], atol=1e-7)
    np.testing.assert_allclose(m.control_effort(t, i2), [0.5, 4 / 3], atol=1e-7)


def test_saturated_fraction():
    f = np.array([[True, False], [True, True], [False, False], [True, False]])
    np.testing.assert_allclose(m.saturated_fraction(f), [0.75, 0.25], atol=0)
    assert m.saturated_fraction([False, False, True]) == pytest.approx(1 / 3, abs=1e-15)
    with pytest.raises(ValidationError) as ei:
        m.saturated_fraction([0, 1, 1])
    assert ei.value.field == "flags"


# --------------------------------------------------------------------------- step response


def _second_order(dt: float = 0.01, tf: float = 12.0):
    wn, zeta = 3.16, 0.316  # Craig example 8.1
    sys = control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2])
    T = np.arange(0.0, tf + dt / 2, dt)
    resp = control.step_response(sys, T)
    return wn, zeta, np.asarray(resp.time), np.asarray(resp.outputs).squeeze()


def test_step_info_against_python_control_and_closed_form():
    wn, zeta, t, y = _second_order()
    dt = t[1] - t[0]
    ref = control.step_info(y, t)
    ours = m.step_info(t, y)
    assert ours["rise_time"] == pytest.approx(ref["RiseTime"], abs=dt)
    assert ours["settling_time"] == pytest.approx(ref["SettlingTime"], abs=dt)
    assert ours["peak_time"] == pytest.approx(ref["PeakTime"], abs=dt)
    assert ours["peak"] == pytest.approx(ref["Peak"], abs=1e-12)
    assert ours["overshoot"] == pytest.approx(ref["Overshoot"], abs=1e-9)
    assert ours["steady_state"] == pytest.approx(ref["SteadyStateValue"], abs=1e-12)
    # closed forms of the underdamped second-order system
    wd = wn * math.sqrt(1 - zeta**2)
    assert ours["overshoot"] == pytest.approx(
        100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), abs=0.05
    )
    assert ours["peak_time"] == pytest.approx(math.pi / wd, abs=dt)

    # rise time from the analytic response, crossings found by root finding: the
    # interpolated crossings are far closer than a sample
    def y_exact(tt):
        phi = math.acos(zeta)
        return 1 - math.exp(-zeta * wn * tt) / math.sqrt(1 - zeta**2) * math.sin(wd * tt + phi)

    t10 = brentq(lambda tt: y_exact(tt) - 0.1, 1e-6, math.pi / wd)
    t90 = brentq(lambda tt: y_exact(tt) - 0.9, 1e-6, math.pi / wd)
    assert ours["rise_time"] == pytest.approx(t90 - t10, abs=1e-3)
    assert ours["peak_time"] == pytest.approx(math.pi / wd, abs=dt / 2)


def test_step_info_final_value_given_and_coarse_grid():
    _, _, t, y = _second_order(dt=0.05)
    dt = t[1] - t[0]
    ref = control.step_info(y, t, final_output=1.0)
    ours = m.step_info(t, y, y_final=1.0)
    assert ours["steady_state"] == 1.0
    for k_ours, k_ref in [
        ("rise_time", "RiseTime"),
        ("settling_time", "SettlingTime"),
        ("peak_time", "PeakTime"),
    ]:
        assert ours[k_ours] == pytest.approx(ref[k_ref], abs=dt)
    assert ours["overshoot"] == pytest.approx(ref["Overshoot"], abs=1e-9)


def test_step_info_negative_offset_step_and_2d():
    _, _, t, y = _second_order()
    base = m.step_info(t, y)
    z = 5.0 - 2.0 * y  # step from 5 down to about 3
    neg = m.step_info(t, z)
    for k in ("overshoot", "rise_time", "settling_time", "peak_time"):
        assert neg[k] == pytest.approx(base[k], abs=1e-9)
    assert neg["peak"] == pytest.approx(5.0 - 2.0 * y.max(), abs=1e-12)
    assert neg["steady_state"] == pytest.approx(z[-1], abs=1e-15)
    both = m.step_info(t, np.column_stack([y, z]))
    for k in base:
        assert both[k].shape == (2,)
        assert both[k][0] == pytest.approx(base[k], abs=1e-12)
        assert both[k][1] == pytest.approx(neg[k], abs=1e-12)


def test_step_info_unsettled_and_no_overshoot():
    t = np.linspace(0.0, 1.0, 101)
    y = 1 - np.exp(-t / 0.1)  # first order, tau = 0.1: rise 10-90 % = tau ln 9
    info = m.step_info(t, y, y_final=1.0)
    assert info["overshoot"] == 0.0
    assert info["rise_time"] == pytest.approx(0.1 * math.log(9), abs=1e-4)
    # settling at 2 %: tau ln 50 = 0.391
    assert info["settling_time"] == pytest.approx(0.1 * math.log(50), abs=5e-4)
    slow = m.step_info(t, 1 - np.exp(-t / 2.0), y_final=1.0)
    assert slow["settling_time"] == math.inf
    assert slow["rise_time"] == math.inf


# --------------------------------------------------------------------------- compensation time


def _recovery(tau, t0=2.0, dt=1e-3, tf=5.0, offset=0.0):
    t = np.arange(0.0, tf + dt / 2, dt)
    e = np.where(t >= t0, 0.1 * np.exp(-(t - t0) / tau), 0.0) + offset
    return t, e


def test_compensation_time_exponential_recovery():
    dt = 1e-3
    for tau in (0.05, 0.2, 0.5):
        t, e = _recovery(tau, dt=dt, offset=0.03)  # a steady pre-disturbance error is removed
        ct = m.compensation_time(t, e, 2.0)
        assert isinstance(ct, float)
        # resolved to samples: the last sample outside the band is at most one period early
        exact = tau * math.log(1 / 0.05)
        assert exact - dt < ct <= exact
    t, e = _recovery(0.2, dt=dt)
    ct10 = m.compensation_time(t, e, 2.0, rel_band=0.1)
    assert 0.2 * math.log(10) - dt < ct10 <= 0.2 * math.log(10)


def test_compensation_time_2d_zero_and_inf():
    t, e1 = _recovery(0.1)
    _, e2 = _recovery(0.3)
    e_none = np.full_like(t, 0.02) + 1e-6 * np.sin(50 * t)  # stays in the 1e-4 band
    e_stuck = np.where(t >= 2.0, 0.1, 0.0)  # steps and never comes back
    E = np.column_stack([e1, e2, e_none, e_stuck])
    ct = m.compensation_time(t, E, 2.0)
    assert ct.shape == (4,)
    assert abs(ct[0] - 0.1 * math.log(20)) <= 1e-3
    assert abs(ct[1] - 0.3 * math.log(20)) <= 1e-3
    assert ct[2] == 0.0
    assert ct[3] == math.inf
    assert m.compensation_time(t, e_none, 2.0) == 0.0
    assert m.compensation_time(t, e_stuck, 2.0) == math.inf


def test_compensation_time_oscillating_recovery():
    # ringing recovery: the last excursion beyond the band, not the first entry, counts
    t = np.arange(0.0, 6.0 + 5e-4, 1e-3)
    x = np.clip(t - 1.0, 0.0, None)
    e = np.where(t >= 1.0, 0.1 * np.exp(-x / 0.5) * np.cos(2 * np.pi * 2 * x), 0.0)
    ct = m.compensation_time(t, e, 1.0)
    # envelope leaves the 5 % band at 0.5 ln 20 = 1.498 s; the last outside sample is on
    # the last lobe whose |cos| peak exceeds the band, so ct <= envelope time
    assert 1.0 < ct <= 0.5 * math.log(20) + 1e-3
    mask = (t >= 1.0) & (np.abs(e) > 0.005)
    assert ct == pytest.approx(t[mask][-1] - 1.0, abs=1e-12)


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "call, field",
    [
        (lambda: m.rms([1.0, 2.0], [1.0, 2.0, 3.0]), "p"),
        (lambda: m.ia([1.0, np.nan], [1.0, 2.0]), "o"),
        (lambda: m.rsd([1.0, 2.0], [1.0, np.inf]), "p"),
        (lambda: m.rms(np.ones((2, 2, 2)), np.ones((2, 2, 2))), "o"),
        (lambda: m.max_abs([]), "e"),
        (lambda: m.iae([0.0, 1.0, 2.0], [1.0, 2.0]), "e"),
        (lambda: m.ise([0.0, 1.0, 1.0], [1.0, 2.0, 3.0]), "t"),
        (lambda: m.itae([0.0, np.nan], [1.0, 2.0]), "t"),
        (lambda: m.control_effort([0.0, 1.0], [[1.0], [np.nan]]), "u"),
        (lambda: m.electrical_energy([0.0, 1.0], [1.0, 2.0], [1.0]), "i"),
        (lambda: m.step_info([0.0, 1.0, 2.0], [1.0, 1.0, 1.0]), "y_final"),
        (lambda: m.step_info([0.0, 1.0], [0.0, 1.0], rise=(0.9, 0.1)), "rise"),
        (lambda: m.step_info([0.0, 1.0], [[0.0, 0.0], [1.0, 1.0]], y_final=[1, 2, 3]), "y_final"),
        (lambda: m.compensation_time([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], 0.0), "t_onset"),
        (lambda: m.compensation_time([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], 2.5), "t_onset"),
        (lambda: m.compensation_time([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], np.nan), "t_onset"),
        (lambda: m.compensation_time([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], 1.0), "pre_window"),
        (
            lambda: m.compensation_time([0.0, 1.0, 2.0], [0.0, 1.0, 0.0], 1.0, rel_band=1.5),
            "rel_band",
        ),
        (lambda: m.tracking_table([[1.0, 2.0]], [1.0, 2.0]), "q"),
    ],
)
def test_validation_errors_name_the_argument(call, field):
    with pytest.raises(ValidationError) as ei:
        call()
    assert ei.value.field == field
    assert str(ei.value).startswith(f"{field}: ")


def test_nan_message_says_where():
    with pytest.raises(ValidationError, match=r"o: must be finite, found nan at index 1"):
        m.rms([1.0, np.nan, 3.0], [1.0, 2.0, 3.0])
