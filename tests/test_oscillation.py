"""armbench.analysis.metrics.oscillation: a limit cycle above the path's band, its frequency
and its share of the RMS, against signals built from known sinusoids."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armbench.analysis import metrics as M
from armbench.util.errors import ValidationError

H = 1e-3
T = np.arange(0.0, 20.0, H)


def test_a_limit_cycle_beside_the_path_error():
    slow = 3e-3 * np.cos(2 * math.pi * 0.15 * T)  # the path error: 3 whole cycles, no trend
    A, f0 = 1e-3, 11.3
    cyc = A * np.sin(2 * math.pi * f0 * T + 0.4)
    o = M.oscillation(T, np.column_stack([slow + cyc, slow]), f_min=1.0)
    # Parseval: the cycle's RMS A / sqrt 2 against the whole RMS sqrt(3e-3^2 / 2 + A^2 / 2)
    share = (A / math.sqrt(2)) / math.sqrt((3e-3**2 + A**2) / 2)
    assert o.frequency[0] == pytest.approx(f0, abs=1 / 20.0)
    assert o.share[0] == pytest.approx(share, rel=2e-3)
    assert o.rms[0] == pytest.approx(A / math.sqrt(2), rel=2e-3)
    assert o.share[1] < 1e-3  # no content above the band (leakage only)


def test_a_trend_and_an_offset_are_not_oscillation():
    x = 0.2 + 0.01 * T + 1e-4 * np.sin(2 * math.pi * 2.3 * T)
    o = M.oscillation(T, x, f_min=1.0)
    assert o.frequency == pytest.approx(2.3, abs=0.05)
    assert o.rms == pytest.approx(1e-4 / math.sqrt(2), rel=2e-3)  # the trend is not in it
    assert o.share == pytest.approx(o.rms / np.sqrt(np.mean(x**2)), rel=1e-12)


def test_the_path_band_and_a_per_joint_edge():
    q = np.column_stack([np.cos(2 * math.pi * 0.5 * T), np.cos(2 * math.pi * 3.0 * T)])
    assert M.path_band(T, q) == pytest.approx([0.5, 3.0], abs=0.05)
    x = q * 0 + 1e-3 * np.sin(2 * math.pi * 2.0 * T)[:, None]
    o = M.oscillation(T, x, f_min=1.5 * M.path_band(T, q))
    assert o.frequency[0] == pytest.approx(2.0, abs=0.05) and o.share[0] > 0.99
    assert o.share[1] < 5e-3  # 2 Hz is inside joint 1's band: leakage only


def test_bad_input():
    with pytest.raises(ValidationError, match="f_min"):
        M.oscillation(T, np.sin(T), f_min=600.0)
    t = T.copy()
    t[5] += 1e-4
    with pytest.raises(ValidationError, match="uniformly"):
        M.oscillation(t, np.sin(T), f_min=1.0)
