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


# ------------------------------------------------- values beyond numbers: never, n/m, failed

INF, NAN = math.inf, math.nan


def kinds_table():
    """The issue's shape: A never recovers on 16 of 20 samples, recovers once (10.33 s),
    is not measurable once, fails once and has no disturbance once; B recovers every
    time, slower than A's one recovery on that sample."""
    a = [INF] * 16 + [10.33, NAN, None, None]
    a_status = ["ok"] * 18 + ["diverged", "ok"]
    b = [float(1 + k) for k in range(20)]  # b[16] = 17.0 > 10.33
    rows = []
    for i in range(20):
        rows.append({"run_id": f"a{i}", "point": 0, "sample": i, "controller": "A",
                     "status": a_status[i], "compensation_time_0": a[i]})  # fmt: skip
        rows.append({"run_id": f"b{i}", "point": 0, "sample": i, "controller": "B",
                     "status": "ok", "compensation_time_0": b[i]})  # fmt: skip
    return table(rows)


def test_value_kinds():
    from armbench.analysis.stats import value_kind

    assert value_kind(1.0) == "value" and value_kind(0) == "value"
    assert value_kind(INF) == "never"
    assert value_kind(NAN) == "not_measurable"
    assert value_kind(None) == "not_applicable"
    assert value_kind(3.0, "diverged") == "failed" and value_kind(None, "error") == "failed"


def test_summary_counts_every_kind_and_orders_never_last():
    s = summarize(kinds_table(), metrics=["compensation_time"])
    st = s["A"]["compensation_time"][0]
    assert (st["runs"], st["value"], st["never"]) == (20, 1, 16)
    assert (st["not_measurable"], st["not_applicable"], st["failed"]) == (1, 1, 1)
    assert st["ranked"] == 17
    # before: median 10.33 from the one finite run; 16 of the 17 ranked runs never did
    assert st["median"] == INF and st["p95"] == INF and st["mean"] == INF
    assert st["p5"] == INF  # 5 % of 17 ranked values falls between 10.33 and the nevers
    assert st["median_ci"] == (INF, INF)
    assert s["A"]["ok"] == 19 and s["A"]["diverged"] == 1
    b = s["B"]["compensation_time"][0]
    assert b["never"] == 0 and b["median"] == 10.5 and b["ranked"] == 20
    # a minority of nevers: the median is a number, the upper percentile never
    cols = table(
        [{"run_id": f"c{i}", "point": 0, "sample": i, "controller": "C", "status": "ok",
          "compensation_time_0": v}
         for i, v in enumerate([1.0, 2, 3, 4, 5, 6, 7, 8, INF, INF, INF])]
    )  # fmt: skip
    c = summarize(cols, metrics=["compensation_time"])["C"]["compensation_time"][0]
    assert (c["median"], c["p5"], c["p95"], c["never"]) == (6.0, 1.5, INF, 3)
    lo, hi = c["median_ci"]
    assert 3.0 <= lo <= 6.0 and hi in (8.0, INF)


def test_paired_treats_never_as_worst_and_says_the_verdict_rests_on_it():
    pairs = paired(kinds_table(), metric="compensation_time")
    (p,) = pairs
    assert (p["a"], p["b"], p["pairs"]) == ("A", "B", 17)
    assert (p["never_a"], p["never_b"], p["both_never"]) == (16, 0, 0)
    assert (p["failed"], p["not_measurable"], p["not_applicable"]) == (1, 1, 1)
    # the one sample both recovered: A faster. That alone named A better (the old answer)
    assert p["finite_pairs"] == 1 and p["finite_mean_diff"] == pytest.approx(10.33 - 17.0)
    assert p["finite_better"] == "A"
    assert p["basis"] == "median" and p["median_diff"] == INF
    assert p["better"] == "B" and p["rests_on_never"] is True
    assert p["a_wins"] == pytest.approx(1 / 17)
    assert p["mean_diff"] == INF and p["median_diff_ci"][0] > 0
    # Wilcoxon on ranks with never beyond every finite difference: any larger number
    # gives the same ranks, so the same p-value
    d = [1e9] * 16 + [10.33 - 17.0]
    assert p["p_value"] == pytest.approx(sps.wilcoxon(d).pvalue)


def test_paired_never_both_ways_and_both_never():
    # A never on 3 samples, B never on 16, both finite on 1 where A is worse by 0.1
    a = [INF] * 3 + [1.0] * 16 + [1.1]
    b = [1.0] * 3 + [INF] * 16 + [1.0]
    p = paired(make_rows(a, b), metric="rms")[0]  # joint 0
    assert (p["never_a"], p["never_b"], p["pairs"]) == (3, 16, 20)
    assert p["median_diff"] == -INF and math.isnan(p["mean_diff"])  # inf - inf: no mean
    assert p["better"] == "A" and p["finite_better"] == "B" and p["rests_on_never"]
    assert p["a_wins"] == pytest.approx(16 / 20)
    # both never on every sample: a tie, resting on the nevers (no finite pair at all)
    q = paired(make_rows([INF] * 5, [INF] * 5), metric="rms")[0]
    assert (q["both_never"], q["pairs"], q["median_diff"]) == (5, 5, 0.0)
    assert q["better"] == "tie" and q["finite_better"] == "n/a" and q["rests_on_never"]
    # finite only: the mean rule as before, nothing resting on nevers
    rng = np.random.default_rng(0)
    x = rng.lognormal(0, 0.3, 30)
    r = paired(make_rows(x + 0.2, x), metric="rms")[0]
    assert r["basis"] == "mean" and r["better"] == "B" and r["rests_on_never"] is False
    assert (r["never_a"], r["never_b"], r["both_never"]) == (0, 0, 0)
    assert r["finite_better"] == "B" and r["mean_diff"] == pytest.approx(0.2)


def test_bootstrap_and_quantiles_keep_inf():
    from armbench.analysis.stats import median, quantile

    assert median([1.0, INF]) == INF and median([1.0, 2.0, INF]) == 2.0
    assert quantile([-INF, INF], 0.5) == 0.0
    x = np.arange(10.0)
    assert list(quantile(x, [0.05, 0.95])) == list(np.percentile(x, [5, 95]))
    assert bootstrap_ci([2.0, 2.0, NAN]) == (2.0, 2.0)  # NaN left out, not inf
    lo, hi = bootstrap_ci([1.0] * 9 + [INF], resamples=500)
    assert lo == 1.0 and hi == INF  # a resample holding the never has an infinite mean
