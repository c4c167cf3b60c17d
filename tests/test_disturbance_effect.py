"""armbench.analysis.metrics.disturbance_effect: a disturbance's effect against its own noise
floor, checked on synthetic responses whose peak, floor, offset and recovery are known in
closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armbench.analysis import metrics as M
from armbench.util.errors import ValidationError

H = 1e-3
T = np.arange(0.0, 12.0 + H / 2, H)
T0 = 2.0


def _response(P: float, c: float, a: float) -> np.ndarray:
    """d = c + (P - c) exp(-a (t - T0)) after the onset, 0 before: a jump to P decaying to
    the permanent offset c."""
    s = T - T0
    return np.where(s >= 0, c + (P - c) * np.exp(-a * np.maximum(s, 0.0)), 0.0)


def _floor(f: float, w: float = 2 * math.pi * 11.3) -> np.ndarray:
    return np.where(T >= T0, f * np.sin(w * (T - T0) + 0.3), 0.0)


def test_recovery_to_the_final_level_is_the_closed_form():
    P, c, a = 4e-3, 1e-3, 2.0  # decays to a permanent offset of 1 mrad
    r = M.disturbance_effect(T, _response(P, c, a), T0, floor=_floor(1e-5), rel_band=0.1)
    # |d - c| = (P - c) exp(-a s) leaves the band 0.1 (P - c) for good at s = ln(10) / a
    s_star = math.log(10.0) / a
    assert r.measurable[0] and s_star - H <= r.time[0] <= s_star
    assert r.offset[0] == pytest.approx(c, rel=1e-6) and r.peak[0] == pytest.approx(P)
    assert r.floor[0] == pytest.approx(1e-5, rel=1e-3)


def test_the_band_never_drops_below_the_floor():
    P, a, f = 4e-3, 2.0, 1.2e-3  # a limit cycle larger than 10 % of the response
    r = M.disturbance_effect(T, _response(P, 0.0, a), T0, floor=_floor(f), rel_band=0.1)
    s_star = math.log(P / r.floor[0]) / a  # where P exp(-a s) falls to the floor's peak
    assert r.measurable[0] and s_star - H <= r.time[0] <= s_star


def test_a_response_within_the_floor_or_under_a_few_counts_is_not_measurable():
    d = _response(2e-4, 0.0, 2.0)
    # 2e-4 against a 1e-4 floor: not 3x above what the loop does by itself
    r = M.disturbance_effect(T, d, T0, floor=_floor(1e-4))
    assert not r.measurable[0] and math.isnan(r.time[0])
    # above the floor, but 2e-4 rad is under 3 counts of 1e-4 rad
    r = M.disturbance_effect(T, d, T0, floor=_floor(1e-6), resolution=1e-4)
    assert not r.measurable[0] and math.isnan(r.time[0])
    r = M.disturbance_effect(T, d, T0, floor=_floor(1e-6), resolution=5e-5)
    assert r.measurable[0] and math.isfinite(r.time[0])


def test_a_response_still_moving_at_the_end_never_recovered():
    s = np.maximum(T - T0, 0.0)
    d = np.where(T >= T0, 1e-3 + 1e-3 * s, 0.0)  # drifts away to the end of the record
    r = M.disturbance_effect(T, d, T0, floor=_floor(1e-6))
    assert r.measurable[0] and r.time[0] == math.inf


def test_per_joint_and_bad_input():
    d = np.column_stack([_response(4e-3, 0.0, 2.0), _response(2e-4, 0.0, 2.0)])
    fl = np.column_stack([_floor(1e-5), _floor(1e-4)])
    r = M.disturbance_effect(T, d, T0, floor=fl, resolution=[1e-5, 1e-5])
    assert r.measurable.tolist() == [True, False]
    assert math.isfinite(r.time[0]) and math.isnan(r.time[1])
    with pytest.raises(ValidationError, match="floor"):
        M.disturbance_effect(T, d, T0, floor=fl[:, :1])
    with pytest.raises(ValidationError, match="final_window"):
        M.disturbance_effect(T, d, T0, floor=fl, final_window=11.0)
    with pytest.raises(ValidationError, match="resolution"):
        M.disturbance_effect(T, d, T0, floor=fl, resolution=-1.0)


def test_the_band_is_at_least_one_count_of_a_quantized_reading():
    q = 1e-4  # one count
    d = np.round(_response(2e-3, 0.0, 2.0) / q) * q
    d[T >= T0 + 5.0] += np.where(np.arange((T >= T0 + 5.0).sum()) % 2 == 0, q, 0.0)  # toggling
    # a 1 % band (2e-5) is a fifth of a count: only the count's floor lets it settle
    r = M.disturbance_effect(T, d, T0, floor=np.zeros_like(d), resolution=q, rel_band=0.01)
    assert r.measurable[0] and math.isfinite(r.time[0]) and r.time[0] < 5.0
    r = M.disturbance_effect(T, d, T0, floor=np.zeros_like(d), resolution=0.0, rel_band=0.01)
    assert r.time[0] == math.inf  # without it the toggling never stays within the band
