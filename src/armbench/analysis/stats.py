"""Statistics of a batch table: spreads with bootstrap intervals, paired comparisons.

* :func:`summarize`: per controller and joint the median, mean, 5th and 95th percentiles
  of a metric over the runs that finished, percentile-bootstrap 95 % intervals of the
  median and of the mean (Efron & Tibshirani, *An Introduction to the Bootstrap*, 1993,
  ch. 13), the failure rate (diverged or error) and the saturated share (runs whose
  command or current hit its limit at some sample).
* :func:`paired`: every pair of controllers on the same plant samples (a sample counts
  when both finished): the median and mean difference A - B, a bootstrap 95 % interval
  of the mean difference (resampling the pairs), the share of samples where A is lower
  (better, for an error metric), and the Wilcoxon signed-rank test's p-value
  (``scipy.stats.wilcoxon``). ``better`` names the controller the interval puts ahead,
  or ``"tie"`` when the interval holds 0.

Bootstraps are seeded (``seed``), so a table always gives the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from armbench.util.errors import ValidationError

__all__ = ["bootstrap_ci", "paired", "summarize", "joints_of"]


def bootstrap_ci(
    x: Any,
    stat: Any = np.mean,
    *,
    level: float = 0.95,
    resamples: int = 2000,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile-bootstrap interval of ``stat`` over the 1-D sample ``x``."""
    a = np.asarray(x, float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return (math.nan, math.nan)
    if a.size == 1:
        return (float(a[0]), float(a[0]))
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, a.size, size=(resamples, a.size))
    boot = stat(a[idx], axis=1)
    lo, hi = np.percentile(boot, [50 * (1 - level), 50 * (1 + level)])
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
    metric: [per joint {"median", "mean", "p5", "p95", "median_ci", "mean_ci"}]}}``
    over the rows of ``point`` (all rows if None)."""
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
        sat = [r for r in ok if any((cols[c][r] or 0) > 0 for c in sat_cols)]
        entry: dict[str, Any] = {
            "runs": len(mine),
            "ok": len(ok),
            "failure_rate": 1 - len(ok) / len(mine) if mine else math.nan,
            "diverged": sum(cols["status"][r] == "diverged" for r in mine),
            "saturated_share": len(sat) / len(ok) if ok else math.nan,
        }
        for m in metrics:
            per = []
            for j in joints_of(cols, m):
                x = np.array([cols[f"{m}_{j}"][r] for r in ok], float)
                x = x[np.isfinite(x)]
                if x.size == 0:
                    per.append({k: math.nan for k in ("median", "mean", "p5", "p95")})
                    continue
                per.append(
                    {
                        "median": float(np.median(x)),
                        "mean": float(np.mean(x)),
                        "p5": float(np.percentile(x, 5)),
                        "p95": float(np.percentile(x, 95)),
                        "median_ci": bootstrap_ci(
                            x, np.median, level=level, resamples=resamples, seed=seed
                        ),
                        "mean_ci": bootstrap_ci(
                            x, np.mean, level=level, resamples=resamples, seed=seed
                        ),
                    }
                )
            entry[m] = per
        out[lb] = entry
    return out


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
    (lower is better): see the module docstring for the fields."""
    from scipy import stats as sps

    cols = _columns(table)
    js = joints_of(cols, metric)
    rows = range(len(cols["run_id"]))
    if point is not None:
        rows = [r for r in rows if cols["point"][r] == point]
    by: dict[str, dict[int, int]] = {}
    for r in rows:
        if cols["status"][r] == "ok":
            by.setdefault(cols["controller"][r], {})[cols["sample"][r]] = r
    labels = list(dict.fromkeys(cols["controller"][r] for r in rows))
    out = []
    for a_i, a in enumerate(labels):
        for b in labels[a_i + 1 :]:
            shared = sorted(set(by.get(a, {})) & set(by.get(b, {})))
            for j in js:
                col = cols[f"{metric}_{j}"]
                xa = np.array([col[by[a][s]] for s in shared], float)  # None (null): nan
                xb = np.array([col[by[b][s]] for s in shared], float)
                d = xa - xb
                d = d[np.isfinite(d)]
                entry: dict[str, Any] = {
                    "a": a,
                    "b": b,
                    "joint": j,
                    "metric": metric,
                    "pairs": int(d.size),
                }
                if d.size == 0:
                    entry.update(better="n/a")
                    out.append(entry)
                    continue
                lo, hi = bootstrap_ci(d, np.mean, level=level, resamples=resamples, seed=seed)
                p = math.nan
                if d.size >= 2 and np.any(d != 0):
                    p = float(sps.wilcoxon(d).pvalue)
                entry.update(
                    median_diff=float(np.median(d)),
                    mean_diff=float(np.mean(d)),
                    mean_diff_ci=(lo, hi),
                    a_wins=float(np.mean(d < 0)),
                    p_value=p,
                    better=a if hi < 0 else b if lo > 0 else "tie",
                )
                out.append(entry)
    return out
