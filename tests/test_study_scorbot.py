"""The SCORBOT four-controller study, short variant (3 s, step at 1.5 s), against stored
figures. The tolerances are loose enough for platform round-off and tight enough to catch
a changed plant, controller or metric (each stored value was measured by this test's run
on the reference machine; see docs/scorbot-study.md for the full 24 s figures)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armbench import metrics as M
from armbench.studies import scorbot

# controller -> (RMS per joint [rad], peak disturbance-induced error [mrad], comp. time [s])
STORED = {
    "PID": ([3.06e-5, 1.0526e-3, 8.236e-4], [0.0, 0.2775, 1.4932], [0.0, 0.0, 0.442]),
    "Fuzzy": ([7.3e-6, 2.73e-5, 7.16e-5], [0.0, 0.0937, 0.4923], [0.0, 0.0, 0.0]),
    "MPC+G": ([2.2e-5, 3.59e-5, 4.64e-5], [0.0001, 0.0715, 0.408], [0.0, 0.0, 0.0]),
    "Computed torque": ([2.66e-5, 5.81e-5, 1.255e-4], [0.0, 0.3784, 1.1568], [0.0, 0.0, 0.039]),
}


@pytest.fixture(scope="module")
def study():
    return scorbot.run(short=True)


def test_every_controller_ran_with_the_disturbance(study):
    assert list(study.results) == list(scorbot.CONTROLLERS)
    for res in study.results.values():
        # the 2 N m elbow step is on from 1.5 s
        assert np.all(res.disturbance[res.t >= 1.5, 2] == 2.0)
        assert np.all(res.disturbance[res.t < 1.5 - 1e-9] == 0.0)
        # every command within the supply limit
        assert np.abs(res.voltage).max() <= 19.1 + 1e-9


@pytest.mark.parametrize("label", list(STORED))
def test_indexes_match_stored(study, label):
    rms, peak, comp = STORED[label]
    res = study.results[label]
    np.testing.assert_allclose(M.rms(res.q_ref, res.q), rms, rtol=0.1, atol=5e-6)
    np.testing.assert_allclose(
        1e3 * study.extra["disturbance_peak"][label], peak, rtol=0.1, atol=0.02
    )
    got = study.extra["compensation_time"][label]
    for g, c in zip(got, comp, strict=True):
        if math.isinf(c):
            assert math.isinf(g)
        else:
            assert g == pytest.approx(c, abs=0.01)


def test_tables_have_the_paper_layout(study):
    t6 = study.table("Table 6 layout")
    assert t6["columns"][1:4] == ["Base RMS", "Base RSD", "Base IA"]
    assert [r[0] for r in t6["rows"]] == list(scorbot.CONTROLLERS)
    # RSD = RMS / reference RMS (Eqs. 12-13), an identity the table must respect
    for row, res in zip(t6["rows"], study.results.values(), strict=True):
        ref_rms = np.sqrt(np.mean(res.q_ref**2, axis=0))
        np.testing.assert_allclose(np.array(row[2::3]), np.array(row[1::3]) / ref_rms, rtol=1e-9)
    t7 = study.table("Table 7 layout")
    assert t7["columns"] == ["Controller", "Base", "Shoulder", "Elbow"]


def test_reference_has_the_papers_size():
    from armbench.studies.scorbot_path import joint_reference

    t = np.arange(0, 24.0, 1e-3)
    q, qd, _ = joint_reference().evaluate(t)
    # Table 6's RMS/RSD pairs imply ~0.87, 0.42, 1.2 rad: within 30 %
    np.testing.assert_allclose(np.sqrt(np.mean(q**2, axis=0)), [0.87, 0.42, 1.2], rtol=0.3)
    # the base moves fastest between 10 and 14 s
    assert 10.0 <= t[np.argmax(np.abs(qd[:, 0]))] <= 14.0


def test_unknown_controller_is_refused():
    from armbench.errors import ValidationError

    with pytest.raises(ValidationError, match="unknown 'LQR'"):
        scorbot.run(short=True, controllers=("LQR",))
