"""Statistics of a batch table: spreads with bootstrap intervals, paired comparisons.

A metric cell of a run is one of five kinds (:func:`value_kind`), kept apart everywhere:

==================  ======================================================================
``value``           a finite number
``never``           ``+inf``: the quantity never happened (``compensation_time``: never
                    recovered); it orders after every number (the worst, for an error)
``not_measurable``  ``NaN`` in a run that finished: the metric applies but could not be
                    measured (no order: counted, left out of medians and pairs)
``not_applicable``  null (``None``) in a run that finished: the metric does not apply to
                    the run (no disturbance, a joint without a motor)
``failed``          the run's ``status`` is not ``ok`` (``diverged``, ``error``): no value
==================  ======================================================================

* :func:`summarize`: per controller and joint the median, mean, 5th and 95th percentiles
  of a metric over the runs that have an order (values and ``never``, with ``inf``
  ordering last: more than half ``never`` gives a median of ``inf``), percentile-bootstrap
  95 % intervals of the median and of the mean (Efron & Tibshirani, *An Introduction to
  the Bootstrap*, 1993, ch. 13), the count of each kind, the failure rate (diverged or
  error) and the saturated share (runs whose command or current hit its limit at some
  sample).
* :func:`paired`: every pair of controllers on the same plant samples (a sample counts
  when both finished with an ordered value): the median and mean difference A - B, a
  bootstrap 95 % interval of the mean difference (resampling the pairs), the share of
  samples where A is lower (better, for an error metric), and the Wilcoxon signed-rank
  test's p-value (``scipy.stats.wilcoxon``). ``better`` names the controller the interval
  puts ahead, or ``"tie"`` when the interval holds 0. ``never`` is the worst value: a
  sample where only A never recovered counts as A worse by more than any number (a
  difference of ``+inf``), both ``never`` as a tie. When such samples exist the mean
  difference is not a number, so the verdict comes from the bootstrap interval of the
  *median* difference (``basis = "median"``), the Wilcoxon test ranks them beyond every
  finite difference, and ``finite_better`` is the verdict of the samples where both are
  finite alone; ``rests_on_never`` says that the two differ.

Bootstraps are seeded (``seed``), so a table always gives the same numbers.

A pandas frame read with the default (numpy) dtypes has NaN for null: its
``not_applicable`` cells then count as ``not_measurable``. Pass the pyarrow table (or
``pd.read_parquet(..., dtype_backend="pyarrow")``) to keep them apart.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from armbench.util.errors import ValidationError

__all__ = [
    "KINDS",
    "bootstrap_ci",
    "describe",
    "joints_of",
    "median",
    "paired",
    "quantile",
    "summarize",
    "value_kind",
]

KINDS = ("value", "never", "not_measurable", "not_applicable", "failed")


def _number(x: Any) -> float | None:
    """A cell as a float, None for null (None, pandas' NA)."""
    if x is None or type(x).__name__ in ("NAType", "NaTType"):
        return None
    return float(x)


def value_kind(x: Any, status: str = "ok") -> str:
    """The kind of one metric cell (see the module docstring)."""
    if status != "ok":
        return "failed"
    v = _number(x)
    if v is None:
        return "not_applicable"
    if math.isnan(v):
        return "not_measurable"
    if v == math.inf:
        return "never"
    if math.isinf(v):  # -inf: no metric gives it; no order to trust
        return "not_measurable"
    return "value"


def quantile(x: Any, q: float | Sequence[float], axis: int = -1) -> Any:
    """Linear-interpolation quantiles (numpy's default method) that order ``+inf`` last
    and ``-inf`` first: between a number and ``inf`` the quantile is ``inf`` (unless it
    falls on the number exactly), between ``-inf`` and ``+inf`` it is 0 (the midpoint of
    two opposite infinities). NaN must be removed first. Equals ``np.percentile(x, 100 q)``
    on finite data."""
    a = np.asarray(x, float)
    qs = np.atleast_1d(np.asarray(q, float))
    if np.all(np.isfinite(a)):
        out = np.percentile(a, 100 * qs, axis=axis)
        return out if np.ndim(q) else out[0]
    s = np.sort(a, axis=axis)
    s = np.moveaxis(s, axis, -1)
    n = s.shape[-1]
    res = []
    for qq in qs:
        h = (n - 1) * qq
        lo, hi = int(math.floor(h)), int(math.ceil(h))
        t = h - lo
        a_, b_ = s[..., lo], s[..., hi]
        with np.errstate(invalid="ignore"):
            mid = a_ + (b_ - a_) * t
        mid = np.where((t == 0) | (a_ == b_), a_, mid)
        mid = np.where(np.isneginf(a_) & np.isposinf(b_) & (t > 0), 0.0, mid)
        res.append(mid)
    out = np.stack(res)
    return out if np.ndim(q) else out[0]


def median(x: Any, axis: int = -1) -> Any:
    """The median, ``inf`` ordering last (see :func:`quantile`); ``np.median`` on finite
    data."""
    a = np.asarray(x, float)
    if np.all(np.isfinite(a)):
        return np.median(a, axis=axis)
    return quantile(a, 0.5, axis=axis)


def bootstrap_ci(
    x: Any,
    stat: Any = np.mean,
    *,
    level: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile-bootstrap interval of ``stat`` over the 1-D sample ``x``. NaN entries
    are left out; ``inf`` stays in (a resample that holds one has a mean of ``inf``, and
    the interval's ends are taken with ``inf`` ordering last)."""
    a = np.asarray(x, float)
    a = a[~np.isnan(a)]
    if a.size == 0:
        return (math.nan, math.nan)
    if a.size == 1:
        return (float(a[0]), float(a[0]))
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, a.size, size=(resamples, a.size))
    with np.errstate(invalid="ignore"):
        boot = np.asarray(stat(a[idx], axis=1), float)
    boot = boot[~np.isnan(boot)]
    if boot.size == 0:
        return (math.nan, math.nan)
    lo, hi = quantile(boot, [0.5 * (1 - level), 0.5 * (1 + level)])
    return float(lo), float(hi)


def _columns(table: Any) -> dict[str, list[Any]]:
    if hasattr(table, "to_pydict"):
        return table.to_pydict()
    if hasattr(table, "to_dict"):  # pandas
        return {k: list(v) for k, v in table.to_dict(orient="list").items()}
    return dict(table)


def joints_of(cols: dict[str, Any], metric: str) -> list[int]:
    js = []
    j = 0
    while f"{metric}_{j}" in cols:
        js.append(j)
        j += 1
    if not js:
        raise ValidationError("metric", f"no column {metric}_0 in the table")
    return js


def describe(
    values: Iterable[Any],
    statuses: Iterable[str] | None = None,
    *,
    level: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
    intervals: bool = True,
) -> dict[str, Any]:
    """One metric column over some runs: ``runs``, the count of each kind (``value``,
    ``never``, ``not_measurable``, ``not_applicable``, ``failed``) and ``ranked`` (values
    and never), and over the ranked cells the ``median``, ``mean``, ``p5``, ``p95`` (inf
    ordering last; NaN when none is ranked) and, with ``intervals``, the bootstrap
    ``median_ci`` and ``mean_ci``."""
    vals = list(values)
    sts = ["ok"] * len(vals) if statuses is None else list(statuses)
    kinds = [value_kind(v, s) for v, s in zip(vals, sts, strict=True)]
    out: dict[str, Any] = {"runs": len(vals), **{k: kinds.count(k) for k in KINDS}}
    x = np.array([float(v) for v, k in zip(vals, kinds, strict=True) if k in ("value", "never")])
    out["ranked"] = int(x.size)
    if x.size == 0:
        out.update({k: math.nan for k in ("median", "mean", "p5", "p95")})
        if intervals:
            out.update(median_ci=(math.nan, math.nan), mean_ci=(math.nan, math.nan))
        return out
    p5, p50, p95 = quantile(x, [0.05, 0.5, 0.95])
    out.update(median=float(p50), mean=float(np.mean(x)), p5=float(p5), p95=float(p95))
    if intervals:
        out["median_ci"] = bootstrap_ci(x, median, level=level, resamples=resamples, seed=seed)
        out["mean_ci"] = bootstrap_ci(x, np.mean, level=level, resamples=resamples, seed=seed)
    return out


def summarize(
    table: Any,
    *,
    metrics: Sequence[str] = ("rms", "max_abs", "iae"),
    point: int | None = 0,
    level: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> dict[str, Any]:
    """``{controller: {"runs", "ok", "failure_rate", "diverged", "saturated_share",
    metric: [per joint :func:`describe`: "median", "mean", "p5", "p95", "median_ci",
    "mean_ci", "runs", "ranked", "value", "never", "not_measurable", "not_applicable",
    "failed"]}}`` over the rows of ``point`` (all rows if None)."""
    cols = _columns(table)
    rows = range(len(cols["run_id"]))
    if point is not None:
        rows = [r for r in rows if cols["point"][r] == point]
    out: dict[str, Any] = {}
    labels = list(dict.fromkeys(cols["controller"][r] for r in rows))
    for lb in labels:
        mine = [r for r in rows if cols["controller"][r] == lb]
        ok = [r for r in mine if cols["status"][r] == "ok"]
        sat_cols = [c for c in cols if c.startswith("saturated_fraction_")]
        sat = [r for r in ok if any((_number(cols[c][r]) or 0) > 0 for c in sat_cols)]
        entry: dict[str, Any] = {
            "runs": len(mine),
            "ok": len(ok),
            "failure_rate": 1 - len(ok) / len(mine) if mine else math.nan,
            "diverged": sum(cols["status"][r] == "diverged" for r in mine),
            "saturated_share": len(sat) / len(ok) if ok else math.nan,
        }
        for m in metrics:
            entry[m] = [
                describe(
                    [cols[f"{m}_{j}"][r] for r in mine],
                    [cols["status"][r] for r in mine],
                    level=level,
                    resamples=resamples,
                    seed=seed,
                )
                for j in joints_of(cols, m)
            ]
        out[lb] = entry
    return out


def _verdict(lo: float, hi: float, a: str, b: str) -> str:
    return a if hi < 0 else b if lo > 0 else "tie"


def paired(
    table: Any,
    *,
    metric: str = "rms",
    point: int | None = 0,
    level: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Paired comparisons of every two controllers on their shared samples, per joint
    (lower is better; ``never`` worst): see the module docstring.

    Fields: ``a``, ``b``, ``joint``, ``metric``, ``pairs`` (samples both finished with an
    ordered value), ``never_a`` / ``never_b`` (only A / only B never), ``both_never``,
    ``failed`` / ``not_measurable`` / ``not_applicable`` (shared samples left out, by the
    first reason that applies), ``median_diff``, ``median_diff_ci``, ``mean_diff``,
    ``mean_diff_ci``, ``a_wins``, ``p_value``, ``basis`` (``"mean"`` or ``"median"``),
    ``better``, and the finite pairs alone: ``finite_pairs``, ``finite_mean_diff``,
    ``finite_mean_diff_ci``, ``finite_better``; ``rests_on_never``."""
    from scipy import stats as sps

    cols = _columns(table)
    js = joints_of(cols, metric)
    rows = range(len(cols["run_id"]))
    if point is not None:
        rows = [r for r in rows if cols["point"][r] == point]
    by: dict[str, dict[int, int]] = {}
    for r in rows:
        by.setdefault(cols["controller"][r], {})[cols["sample"][r]] = r
    labels = list(dict.fromkeys(cols["controller"][r] for r in rows))
    boot = {"level": level, "resamples": resamples, "seed": seed}
    out = []
    for a_i, a in enumerate(labels):
        for b in labels[a_i + 1 :]:
            shared = sorted(set(by.get(a, {})) & set(by.get(b, {})))
            for j in js:
                col = cols[f"{metric}_{j}"]
                left = {"failed": 0, "not_measurable": 0, "not_applicable": 0}
                d_list: list[float] = []  # every ranked pair
                f_list: list[float] = []  # the pairs of two finite values
                never_a = never_b = both = 0
                for s in shared:
                    ra, rb = by[a][s], by[b][s]
                    ka = value_kind(col[ra], cols["status"][ra])
                    kb = value_kind(col[rb], cols["status"][rb])
                    why = next((k for k in left if k in (ka, kb)), None)
                    if why is not None:
                        left[why] += 1
                        continue
                    if ka == kb == "never":
                        both += 1
                        d_list.append(0.0)  # both never: a tie
                    elif ka == "never":
                        never_a += 1
                        d_list.append(math.inf)
                    elif kb == "never":
                        never_b += 1
                        d_list.append(-math.inf)
                    else:
                        d_list.append(float(col[ra]) - float(col[rb]))
                        f_list.append(d_list[-1])
                d = np.array(d_list, float)
                finite = np.array(f_list, float)
                entry: dict[str, Any] = {
                    "a": a,
                    "b": b,
                    "joint": j,
                    "metric": metric,
                    "pairs": int(d.size),
                    "never_a": never_a,
                    "never_b": never_b,
                    "both_never": both,
                    **left,
                }
                fin = _mean_verdict(finite, a, b, boot)
                entry.update({f"finite_{k}": v for k, v in fin.items()})
                if d.size == 0:
                    entry.update(better="n/a", rests_on_never=False)
                    out.append(entry)
                    continue
                ranked = d
                if never_a or never_b:
                    # ranks for the test: never beyond every finite difference
                    big = 2.0 * float(np.max(np.abs(finite), initial=0.0)) + 1.0
                    ranked = np.where(np.isinf(d), np.sign(d) * big, d)
                p = math.nan
                if d.size >= 2 and np.any(ranked != 0):
                    p = float(sps.wilcoxon(ranked).pvalue)
                md_lo, md_hi = bootstrap_ci(d, median, **boot)
                with np.errstate(invalid="ignore"):
                    mean = float(np.mean(d))
                entry.update(
                    median_diff=float(median(d)),
                    median_diff_ci=(md_lo, md_hi),
                    a_wins=float(np.mean(d < 0)),
                    p_value=p,
                )
                if never_a or never_b:
                    entry.update(
                        mean_diff=mean,  # inf, -inf, or NaN when both directions occur
                        mean_diff_ci=(math.nan, math.nan),
                        basis="median",
                        better=_verdict(md_lo, md_hi, a, b),
                    )
                else:
                    # no one-sided never: both-never ties (0) join the finite differences
                    mv = _mean_verdict(d, a, b, boot)
                    entry.update(
                        mean_diff=mv["mean_diff"],
                        mean_diff_ci=mv["mean_diff_ci"],
                        basis="mean",
                        better=mv["better"],
                    )
                entry["rests_on_never"] = bool(
                    (never_a or never_b or both) and entry["better"] != entry["finite_better"]
                )
                out.append(entry)
    return out


def _mean_verdict(d: np.ndarray, a: str, b: str, boot: dict[str, Any]) -> dict[str, Any]:
    """The verdict of finite differences: the bootstrap interval of the mean."""
    if d.size == 0:
        return {"pairs": 0, "mean_diff": math.nan, "mean_diff_ci": (math.nan, math.nan),
                "better": "n/a"}  # fmt: skip
    lo, hi = bootstrap_ci(d, np.mean, **boot)
    return {
        "pairs": int(d.size),
        "mean_diff": float(np.mean(d)),
        "mean_diff_ci": (lo, hi),
        "better": _verdict(lo, hi, a, b),
    }
