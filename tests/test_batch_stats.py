"""Batch statistics against closed forms and scipy: bootstrap intervals, percentiles,
paired comparisons (Wilcoxon), failure rates."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from armbench.batch import bootstrap_ci, paired, summarize


def test_bootstrap_interval_of_the_mean_matches_the_normal_theory():
    rng = np.random.default_rng(0)
    x = rng.normal(3.0, 2.0, 400)
    lo, hi = bootstrap_ci(x, np.mean, resamples=4000, seed=1)
    half = 1.959964 * x.std(ddof=1) / math.sqrt(x.size)
    assert (lo + hi) / 2 == pytest.approx(x.mean(), abs=0.1 * half)
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.08)
    ref = sps.bootstrap(
        (x,), np.mean, n_resamples=4000, method="percentile", random_state=np.random.default_rng(5)
    ).confidence_interval
    assert lo == pytest.approx(ref.low, abs=0.1 * half)
    assert hi == pytest.approx(ref.high, abs=0.1 * half)
    # seeded: the same interval every time
    assert bootstrap_ci(x, np.mean, resamples=4000, seed=1) == (lo, hi)


def table(rows):
    cols = {k: [r[k] for r in rows] for k in rows[0]}
    return cols


def make_rows(a_vals, b_vals, a_status=None):
    rows = []
    for i, (a, b) in enumerate(zip(a_vals, b_vals, strict=True)):
        sa = "ok" if a_status is None else a_status[i]
        rows.append({"run_id": f"a{i}", "point": 0, "sample": i, "controller": "A", "status": sa,
                     "rms_0": a, "rms_1": 2 * a, "saturated_fraction_0": 0.0,
                     "saturated_fraction_1": 0.1 if i % 4 == 0 else 0.0})  # fmt: skip
        rows.append({"run_id": f"b{i}", "point": 0, "sample": i, "controller": "B", "status": "ok",
                     "rms_0": b, "rms_1": 2 * b, "saturated_fraction_0": 0.0,
                     "saturated_fraction_1": 0.0})  # fmt: skip
    return table(rows)


def test_summary_percentiles_and_failures():
    a = np.arange(1.0, 101.0)
    status = ["ok"] * 100
    status[7] = "diverged"
    status[8] = "error"
    t = make_rows(a, a + 1, status)
    s = summarize(t, metrics=["rms"])
    ok = np.delete(a, [7, 8])
    assert s["A"]["runs"] == 100 and s["A"]["ok"] == 98
    assert s["A"]["failure_rate"] == pytest.approx(0.02)
    assert s["A"]["diverged"] == 1
    # samples 0, 4, 8, ... saturate on joint 1; 8 failed: 24 of the 98 that finished
    assert s["A"]["saturated_share"] == pytest.approx(24 / 98)
    assert s["B"]["saturated_share"] == 0.0
    st = s["A"]["rms"][0]
    assert st["median"] == np.median(ok)
    assert st["p5"] == pytest.approx(np.percentile(ok, 5))
    assert st["p95"] == pytest.approx(np.percentile(ok, 95))
    assert st["median_ci"][0] < st["median"] < st["median_ci"][1]
    assert s["A"]["rms"][1]["median"] == 2 * np.median(ok)


def test_paired_comparison_finds_the_better_controller():
    rng = np.random.default_rng(2)
    base = rng.lognormal(0.0, 0.5, 60)  # plant samples differ a lot ...
    a = base + 0.1 + rng.normal(0, 0.02, 60)  # ... but A is 0.1 worse on each one
    b = base.copy()
    status = ["ok"] * 60
    status[3] = "diverged"
    pairs = paired(make_rows(a, b, status), metric="rms")
    j0 = next(p for p in pairs if p["joint"] == 0)
    assert (j0["a"], j0["b"], j0["pairs"]) == ("A", "B", 59)  # the diverged sample is unpaired
    d = np.delete(a - b, 3)
    assert j0["mean_diff"] == pytest.approx(d.mean())
    assert j0["mean_diff_ci"][0] < 0.1 < j0["mean_diff_ci"][1]
    assert j0["better"] == "B"
    assert j0["a_wins"] == 0.0
    assert j0["p_value"] == pytest.approx(sps.wilcoxon(d).pvalue)
    # the unpaired view could not tell: the spread of the samples swamps the difference
    assert sps.mannwhitneyu(np.delete(a, 3), b).pvalue > 0.05
    # equal controllers: a tie
    tie = paired(make_rows(b + rng.normal(0, 0.01, 60), b), metric="rms")
    assert {p["better"] for p in tie} == {"tie"}
