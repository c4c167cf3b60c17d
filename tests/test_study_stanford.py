"""Study "stanford": registered, every case runs (the short variant), the tables have the
layout the report reads, the figures are drawn and written, and on the full coupling case
the adaptive controls beat the mismatched computed torque by orders of magnitude (the one
finding of the thesis that holds by a wide margin in our simulation)."""

from __future__ import annotations

import numpy as np
import pytest

from armbench import studies
from armbench.studies import stanford
from armbench.util.errors import ValidationError


def test_registered_and_described():
    assert "stanford" in studies.names()
    assert "Lozano-Landau" in studies.describe("stanford") or "MRAC" in studies.describe("stanford")


def test_short_variant_runs_every_case(tmp_path):
    res = studies.run("stanford", short=True, figures=True, figure_dir=str(tmp_path))
    by_case = res.extra["by_case"]
    assert tuple(by_case) == stanford.CASES
    assert set(by_case["grasp"]) == {"control 1", "control 2", "control 3"}
    assert set(by_case["supervisor"]) == {"control 1", "control 2", "supervisor"}
    assert set(by_case["parabolic"]) == {"control 1", "control 2", "control 3", "computed torque"}
    table = res.table("RMS and peak")
    assert table["columns"][:2] == ["Case", "Controller"] and len(table["columns"]) == 8
    assert len(table["rows"]) == sum(len(v) for v in by_case.values())
    for row in table["rows"]:
        assert all(np.isfinite(v) and v >= 0 for v in row[2:])
    for label, r in res.results.items():
        assert r.t[-1] == pytest.approx(0.4), label
        assert np.all(np.isfinite(r.q))
    # the supervisor's decisions reached its Result and the figures
    sup = by_case["supervisor"]["supervisor"].controller_stats
    assert sup["choice"].shape == (by_case["supervisor"]["supervisor"].t.size, 3)
    for name in ("references", "errors-step", "supervisor-choice", "inertia-grasp"):
        assert name in res.figures
        assert (tmp_path / f"{name}.png").stat().st_size > 10_000
    assert res.notes["parabolic: control 1.n_params"] == 11
    assert res.notes["parabolic: control 3.n_params"] == 7


def test_step_starts_off_the_reference_and_the_supervisor_case_too():
    ref, dur, q0 = stanford.reference("step")
    np.testing.assert_allclose(ref.evaluate(0.0)[0] - q0, stanford.STEP)
    ref, dur, q0 = stanford.reference("supervisor")
    assert dur == pytest.approx(3.6)
    np.testing.assert_allclose(ref.evaluate(0.0)[0] - q0, [-0.02, 0.02, -0.01])


def test_parabolic_moves_are_rest_to_rest_with_the_stated_peaks():
    ref, dur, _ = stanford.reference("parabolic")
    t = np.linspace(0.0, dur, 3001)
    q, qd, qdd = ref.evaluate(t)
    np.testing.assert_allclose(q[-1] - q[0], [1.5, 1.0, 0.4], atol=1e-12)
    np.testing.assert_allclose(np.abs(qd).max(axis=0), [3.0, 2.0, 0.8], rtol=1e-3)
    assert np.abs(qd[-1]).max() < 1e-12
    # velocity is the integral of acceleration, position of velocity (trapezoid)
    dt = t[1] - t[0]
    np.testing.assert_allclose(
        np.cumsum((qd[1:] + qd[:-1]) / 2 * dt, axis=0), q[1:] - q[0], atol=1e-6
    )
    # the effective-inertia motion's accelerations jump at t = 0.85 s
    ref, _, _ = stanford.reference("effective-inertia")
    a = ref.evaluate(np.array([0.85 - 1e-6, 0.85 + 1e-6]))[2]
    assert np.all(np.sign(a[0]) == -np.sign(a[1])) and np.abs(a).min() > 1.0


def test_coupling_case_adaptive_controls_beat_mismatched_computed_torque():
    res = studies.run("stanford", cases=["coupling-inertia"], figures=False)
    runs = res.extra["by_case"]["coupling-inertia"]
    after = {c: stanford.rms_peak(r, stanford.LEARN)[0] for c, r in runs.items()}
    ct = stanford.score(after["computed torque"])
    for c in ("control 1", "control 2", "control 3"):
        assert stanford.score(after[c]) < ct / 100, c
    rows = {r[0]: r for r in res.extra["findings"]}
    assert any("coupling" in k for k in rows)


def test_unknown_case_names_the_option():
    with pytest.raises(ValidationError) as e:
        studies.run("stanford", cases=["nope"])
    assert e.value.field == "cases"
