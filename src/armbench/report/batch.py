"""The report of a batch folder (Monte Carlo, sweep, tuning or an equal-budget comparison):
one self-contained HTML page, offline like the run report (plotly.js, the style sheet and
the renderer inlined).

Sections: the spread of each metric per controller and joint (median, mean, 5th-95th
percentiles, bootstrap 95 % intervals, the share of runs that never did / were not
measurable / had no such metric, failure rate, saturated share), the paired comparisons on
the same samples ('never' the worst, and when a verdict rests on such samples),
robustness bands (percentile envelopes of the tracking error over time per controller),
box plots per controller and joint, sensitivity (the metric against each sampled
parameter, with Spearman's rank correlation), the tuning history (objective and
best-so-far per trial), and the batch's manifest.

:func:`write_batch_report` reads only the folder's Parquet files, so a report can be
rebuilt from a batch at any time (``armbench report DIR``, :func:`is_batch_folder`).
"""

from __future__ import annotations

import datetime as _dt
import html
import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from armbench.report.figures import COLORS
from armbench.report.html import page_head, script_json, table_html, versions
from armbench.report.tables import format_cell
from armbench.util.atomic import atomic_write_text
from armbench.util.errors import ValidationError

__all__ = [
    "batch_payload",
    "default_metric",
    "is_batch_folder",
    "render_batch_html",
    "write_batch_report",
]

esc = html.escape

_JS = r"""
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("armbench-batch").textContent);
  var n = 0;
  function rgba(hex, a) {
    var v = parseInt(hex.slice(1), 16);
    return "rgba(" + (v >> 16 & 255) + "," + (v >> 8 & 255) + "," + (v & 255) + "," + a + ")";
  }
  function layout(p, xlabel, ylabel, extra) {
    var l = {title: {text: p.title, font: {size: 14}, x: 0.01, xanchor: "left"},
             margin: {l: 66, r: 14, t: 36, b: 70}, xaxis: {title: {text: xlabel}},
             yaxis: {title: {text: ylabel}}, hovermode: "closest",
             legend: {orientation: "h", x: 0, y: -0.22, yanchor: "top", font: {size: 11}}};
    return Object.assign(l, extra || {});
  }
  function draw(id, traces, lay) {
    Plotly.newPlot(document.getElementById(id), traces, lay,
                   {responsive: true, displaylogo: false});
    n += 1;
  }
  data.bands.forEach(function (p) {
    var tr = [];
    p.traces.forEach(function (c) {
      var g = c.name;
      tr.push({x: c.t, y: c.p95, mode: "lines", line: {width: 0}, legendgroup: g,
               showlegend: false, hoverinfo: "skip", type: "scatter"});
      tr.push({x: c.t, y: c.p5, mode: "lines", line: {width: 0}, fill: "tonexty",
               fillcolor: rgba(c.color, 0.15), legendgroup: g, name: g + " 5-95 %",
               type: "scatter"});
      tr.push({x: c.t, y: c.p75, mode: "lines", line: {width: 0}, legendgroup: g,
               showlegend: false, hoverinfo: "skip", type: "scatter"});
      tr.push({x: c.t, y: c.p25, mode: "lines", line: {width: 0}, fill: "tonexty",
               fillcolor: rgba(c.color, 0.3), legendgroup: g, name: g + " 25-75 %",
               type: "scatter"});
      tr.push({x: c.t, y: c.p50, mode: "lines", line: {color: c.color, width: 1.5},
               legendgroup: g, name: g + " median", type: "scatter"});
    });
    draw(p.id, tr, layout(p, "t [s]", p.ylabel));
  });
  data.boxes.forEach(function (p) {
    var tr = p.traces.map(function (c) {
      return {y: c.y, name: c.name, type: "box", boxpoints: "outliers",
              marker: {color: c.color}, line: {color: c.color}};
    });
    draw(p.id, tr, layout(p, "", p.ylabel, {showlegend: false}));
  });
  data.scatters.forEach(function (p) {
    var tr = p.traces.map(function (c) {
      return {x: c.x, y: c.y, name: c.name, type: "scatter", mode: "markers",
              marker: {color: c.color, size: 5, opacity: 0.7}};
    });
    draw(p.id, tr, layout(p, p.xlabel, p.ylabel));
  });
  data.history.forEach(function (p) {
    var tr = [];
    p.traces.forEach(function (c) {
      tr.push({x: c.x, y: c.y, name: c.name + " trial", type: "scatter", mode: "markers",
               marker: {color: c.color, size: 5, opacity: 0.6}});
      tr.push({x: c.x, y: c.best, name: c.name + " best so far", type: "scatter",
               mode: "lines", line: {color: c.color, width: 1.6, shape: "hv"}});
    });
    draw(p.id, tr, layout(p, "trial", "objective", {yaxis: {type: "log",
         title: {text: "objective (lower is better)"}}}));
  });
  document.body.setAttribute("data-rendered", String(n));
})();
"""


def _finite(xs: Sequence[Any]) -> list[float | None]:
    out: list[float | None] = []
    for x in xs:
        f = float(x) if x is not None else math.nan
        out.append(float(f"{f:.6g}") if math.isfinite(f) else None)
    return out


def _read(folder: Path) -> dict[str, Any]:
    """The folder's tables: runs (or the comparison's held-out table), envelopes, trials."""
    from armbench.batch.store import read_json_object as read_json
    from armbench.batch.store import read_parquet

    got: dict[str, Any] = {"manifest": {}, "trials": {}}
    mf = folder / "batch.json"
    if mf.exists():
        got["manifest"] = read_json(mf)
    comp = folder / "comparison.parquet"
    if comp.exists():
        got["runs"] = read_parquet(comp)
        envs = []
        for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
            if (sub / "trials.parquet").exists():
                m = read_json(sub / "batch.json")
                got["trials"][m.get("controller", sub.name)] = read_parquet(sub / "trials.parquet")
            if (sub / "envelopes.parquet").exists():
                envs.append(read_parquet(sub / "envelopes.parquet"))
        got["envelopes"] = envs
        got["manifest"] = {"kind": "compare", "tunings": sorted(got["trials"])}
    elif (folder / "runs.parquet").exists():
        got["runs"] = read_parquet(folder / "runs.parquet", need=["run_id", "controller", "status"])
        env = folder / "envelopes.parquet"
        got["envelopes"] = [read_parquet(env)] if env.exists() else []
        if (folder / "trials.parquet").exists():
            label = got["manifest"].get("controller", "controller")
            got["trials"][label] = read_parquet(folder / "trials.parquet")
    else:
        raise ValidationError("batch", f"{folder} holds no runs.parquet (is the batch finished?)")
    return got


def _g(x: float) -> str:
    """A number of an interval's text: 4 digits, ∞ for never."""
    return format_cell(float(x))


def _share(k: int, n: int) -> float:
    return k / n if n else math.nan


def _summary_tables(summary: Mapping[str, Any], metrics: Sequence[str]) -> list[dict[str, Any]]:
    tables = []
    for m in metrics:
        rows = []
        kinds = [
            k
            for k in ("never", "not_measurable", "not_applicable")
            if any(st.get(k, 0) for s in summary.values() for st in s.get(m, []))
        ]
        for label, s in summary.items():
            for j, st in enumerate(s.get(m, [])):
                ci = st.get("median_ci", (math.nan, math.nan))
                rows.append(
                    [
                        label,
                        j,
                        st["median"],
                        st["mean"],
                        st["p5"],
                        st["p95"],
                        f"[{_g(ci[0])}, {_g(ci[1])}]",
                        f"{s['ok']}/{s['runs']}",
                        *(_share(st[k], st["runs"]) for k in kinds),
                        s["failure_rate"],
                        s["saturated_share"],
                    ]
                )
        names = {"never": "never", "not_measurable": "not measurable", "not_applicable": "n/a"}
        caption = (
            "median, mean and 5th/95th percentiles over the runs that finished with a value, "
            "'never' (∞, e.g. never recovered) ordering last: a median of ∞ means half the "
            "runs or more never did; bootstrap 95 % interval of the median; failure rate = "
            "diverged or error"
        )
        if kinds:
            caption += "; " + ", ".join(names[k] for k in kinds) + ": share of the runs"
        tables.append(
            {
                "title": f"{m} over the samples",
                "caption": caption,
                "columns": [
                    "controller",
                    "joint",
                    "median",
                    "mean",
                    "p5",
                    "p95",
                    "median 95 % CI",
                    "ok runs",
                    *(names[k] for k in kinds),
                    "failure rate",
                    "saturated share",
                ],  # fmt: skip
                "rows": rows,
                "best": [
                    None,
                    None,
                    "min",
                    "min",
                    "min",
                    "min",
                    None,
                    None,
                    *(["min"] * len(kinds)),
                    "min",
                    "min",
                ],  # fmt: skip
            }
        )
    return tables


def _sweep_table(runs: Any, mf: Mapping[str, Any], metric: str) -> dict[str, Any]:
    """Median of the metric per sweep point, controller and joint (the statistics below
    are of point 0), 'never' ordering last."""
    from armbench.analysis.stats import describe

    cols = runs.to_pydict()
    axes = list(mf.get("axes", {}))
    n = 0
    while f"{metric}_{n}" in cols:
        n += 1
    groups: dict[tuple[int, str], list[int]] = {}
    for i, (p, c) in enumerate(zip(cols["point"], cols["controller"], strict=True)):
        groups.setdefault((p, c), []).append(i)
    rows = []
    for (p, c), idx in sorted(groups.items()):
        ok = [i for i in idx if cols["status"][i] == "ok"]
        med, never = [], 0
        for j in range(n):
            d = describe([cols[f"{metric}_{j}"][i] for i in ok], intervals=False)
            med.append(d["median"])
            never += d["never"]
        vals = [cols[a][idx[0]] if a in cols else "" for a in axes]
        rows.append([p, *vals, c, *med, _share(never, len(ok) * n), 1 - len(ok) / len(idx)])
    return {
        "title": f"sweep: median {metric} per point",
        "caption": "every point on the same plant samples, 'never' (inf) ordering last; "
        "never: share of the joint-runs that finished; failure rate = diverged or error",
        "columns": [
            "point",
            *axes,
            "controller",
            *(f"joint {j}" for j in range(n)),
            "never",
            "failure rate",
        ],
        "rows": rows,
        "best": [None, *([None] * len(axes)), None, *(["min"] * n), "min", "min"],
    }


def verdict_note(p: Mapping[str, Any]) -> str:
    """What a paired verdict rests on, in words ('' when only on finite pairs)."""
    parts = []
    if p.get("never_a"):
        parts.append(f"{p['never_a']} where only {p['a']} never")
    if p.get("never_b"):
        parts.append(f"{p['never_b']} where only {p['b']} never")
    if p.get("both_never"):
        parts.append(f"{p['both_never']} where both never (ties)")
    text = ", ".join(parts)
    if p.get("rests_on_never"):
        fb, k = p.get("finite_better", "n/a"), p.get("finite_pairs", 0)
        if not k:
            text += "; the verdict rests on them: no sample where both are finite"
        else:
            said = "no clear winner" if fb == "tie" else f"{fb} better"
            many = "sample" if k == 1 else "samples"
            text += f"; the verdict rests on them: the {k} {many} where both are finite say {said}"
    left = [f"{p[k]} {k.replace('_', ' ')}" for k in ("not_measurable", "failed") if p.get(k)]
    if left:
        text += ("; " if text else "") + "left out: " + ", ".join(left)
    return text


def _paired_table(pairs: Sequence[Mapping[str, Any]], metric: str) -> dict[str, Any]:
    rows = []
    for p in pairs:
        if p.get("better") == "n/a":
            continue
        basis = p.get("basis", "mean")
        lo, hi = p["median_diff_ci"] if basis == "median" else p["mean_diff_ci"]
        rows.append(
            [
                f"{p['a']} vs {p['b']}",
                p["joint"],
                p["pairs"],
                p["median_diff"],
                f"[{_g(lo)}, {_g(hi)}] ({basis})",
                p["a_wins"],
                p["p_value"],
                p["better"],
                verdict_note(p),
            ]
        )
    return {
        "title": f"paired comparisons on {metric} (same plant samples)",
        "caption": "difference A - B per sample (lower is better; 'never' worst: a sample "
        "where only A never is A worse by more than any number); bootstrap 95 % interval of "
        "the mean difference, or of the median difference where 'never' samples make the "
        "mean infinite; share of samples A wins; Wilcoxon signed-rank p-value",
        "columns": [
            "A vs B",
            "joint",
            "pairs",
            "median A-B",
            "A-B 95 % CI",
            "A wins",
            "p-value",
            "better",
            "never, left out",
        ],  # fmt: skip
        "rows": rows,
        "best": [None] * 9,
    }


def batch_payload(got: Mapping[str, Any], metric: str = "rms") -> tuple[dict[str, Any], dict]:
    """(plot data for the page, spearman table) from a folder's tables."""
    from scipy import stats as sps

    runs = got["runs"].to_pydict()
    labels = list(dict.fromkeys(runs["controller"]))
    color = {lb: COLORS[k % len(COLORS)] for k, lb in enumerate(labels)}
    n = 0
    while f"{metric}_{n}" in runs:
        n += 1
    ok = [i for i, s in enumerate(runs["status"]) if s == "ok" and runs["point"][i] == 0]
    payload: dict[str, Any] = {"bands": [], "boxes": [], "scatters": [], "history": []}
    # robustness bands, point 0
    for env in got.get("envelopes", []):
        e = env.to_pydict()
        for j in range(n):
            traces = []
            for lb in labels:
                idx = [
                    i
                    for i in range(len(e["t"]))
                    if e["controller"][i] == lb and e["joint"][i] == j and e["point"][i] == 0
                ]
                if not idx:
                    continue
                tr = {"name": esc(lb), "color": color[lb], "t": _finite([e["t"][i] for i in idx])}
                for p in (5, 25, 50, 75, 95):
                    tr[f"p{p}"] = _finite([e[f"p{p}"][i] for i in idx])
                traces.append(tr)
            if traces:
                found = next((b for b in payload["bands"] if b["joint"] == j), None)
                if found is None:
                    payload["bands"].append(
                        {
                            "id": f"band-j{j}",
                            "joint": j,
                            "title": f"joint {j}: tracking error e = q_ref - q over runs",
                            "ylabel": "e [rad]",
                            "traces": traces,
                        }
                    )
                else:
                    found["traces"] += traces
    # box plots per joint (a box draws numbers: its name counts the runs that never did)
    for j in range(n):
        traces = []
        for lb in labels:
            ys = [runs[f"{metric}_{j}"][i] for i in ok if runs["controller"][i] == lb]
            never = sum(y is not None and float(y) == math.inf for y in ys)
            name = f"{lb} ({never} never)" if never else lb
            traces.append({"name": esc(name), "color": color[lb], "y": _finite(ys)})
        payload["boxes"].append(
            {
                "id": f"box-j{j}",
                "title": f"joint {j}: {metric} per controller",
                "ylabel": metric,
                "traces": traces,
            }  # fmt: skip
        )
    # sensitivity: every sampled (numeric, varying) parameter
    base = {"run_id", "point", "sample", "controller", "seed", "status", "message", "elapsed_s"}
    from armbench.batch.run import METRICS

    per_joint = re.compile(r"^(" + "|".join(METRICS) + r")_\d+$")
    params = [
        c
        for c, v in runs.items()
        if c not in base
        and not per_joint.match(c)
        and all(isinstance(x, int | float) or x is None for x in v)
        and len({x for x in v if x is not None}) > 1
    ]
    spear = {
        "title": f"sensitivity: Spearman rank correlation of {metric} with each sampled value",
        "caption": "per controller and joint, over the runs that finished (|rho| near 1: the "
        "metric follows the parameter; p: the test of rho = 0)",
        "columns": ["parameter", "controller", "joint", "rho", "p-value", "runs"],
        "rows": [],
        "best": [None] * 6,
    }
    for k, prm in enumerate(params):
        traces = []
        for lb in labels:
            mine = [i for i in ok if runs["controller"][i] == lb]
            x = np.array([runs[prm][i] for i in mine], float)
            y = np.array(
                [
                    np.nanmean(np.array([runs[f"{metric}_{j}"][i] for j in range(n)], float))
                    for i in mine
                ]
            )
            traces.append({"name": esc(lb), "color": color[lb], "x": _finite(x), "y": _finite(y)})
            for j in range(n):
                yj = np.array([runs[f"{metric}_{j}"][i] for i in mine], float)
                good = np.isfinite(x) & np.isfinite(yj)
                if good.sum() >= 3 and np.ptp(x[good]) > 0 and np.ptp(yj[good]) > 0:
                    r = sps.spearmanr(x[good], yj[good])
                    spear["rows"].append(
                        [prm, lb, j, float(r.statistic), float(r.pvalue), int(good.sum())]
                    )
        payload["scatters"].append(
            {
                "id": f"sens-{k}",
                "title": f"{esc(metric)} (mean over joints) against {esc(prm)}",
                "xlabel": esc(prm),
                "ylabel": metric,
                "traces": traces,
            }
        )
    # tuning history
    if got.get("trials"):
        traces = []
        for k, (lb, t) in enumerate(got["trials"].items()):
            d = t.to_pydict()
            vals = [float(v) for v in d["value"]]
            best = list(np.minimum.accumulate(vals)) if vals else []
            traces.append(
                {
                    "name": esc(lb),
                    "color": color.get(lb, COLORS[k % len(COLORS)]),
                    "x": list(d["trial"]),
                    "y": _finite(vals),
                    "best": _finite(best),
                }
            )
        payload["history"].append({"id": "history", "title": "tuning history", "traces": traces})
    return payload, spear


def render_batch_html(folder: str | Path, *, title: str | None = None, metric: str = "rms") -> str:
    """The page for a batch folder (see :func:`write_batch_report`)."""
    from armbench.analysis.stats import paired, summarize

    folder = Path(folder)
    got = _read(folder)
    mf = got["manifest"]
    title = title or f"batch: {mf.get('scenario_name') or folder.name} ({mf.get('kind', '?')})"
    metrics = [metric] + [m for m in ("max_abs", "iae") if m != metric]
    summary = summarize(got["runs"], metrics=metrics)
    pairs = paired(got["runs"], metric=metric)
    payload, spear = batch_payload(got, metric)
    tables = [*_summary_tables(summary, metrics)]
    if mf.get("kind") == "sweep":
        tables.insert(0, _sweep_table(got["runs"], mf, metric))
    if pairs:
        tables.append(_paired_table(pairs, metric))
    if spear["rows"]:
        tables.append(spear)
    tables_html = "\n".join(table_html(tb, i) for i, tb in enumerate(tables))

    def divs(key: str, cls: str = "plot") -> str:
        return "".join(f'<div class="{cls}" id="{esc(p["id"])}"></div>' for p in payload[key])

    vers = versions()
    now = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    manifest_rows = "".join(
        f"<tr><th scope='row'>{esc(str(k))}</th><td><code>{esc(json.dumps(v))}</code></td></tr>"
        for k, v in mf.items()
    )
    vers_rows = "".join(
        f"<tr><th scope='row'>{esc(str(k))}</th><td>{esc(str(v))}</td></tr>"
        for k, v in vers.items()
    )
    n_runs = got["runs"].num_rows
    sections = [
        f'<section id="tables"><h2>Statistics</h2>{tables_html}</section>',
    ]
    if payload["bands"]:
        sections.append(
            '<section id="bands"><h2>Robustness bands</h2><p class="hint">Percentiles of the '
            "tracking error over the runs at each time (5-95 %, 25-75 %, median).</p>"
            f'<div class="plots">{divs("bands")}</div></section>'
        )
    sections.append(
        f'<section id="boxes"><h2>Spread per controller</h2><div class="plots">{divs("boxes")}'
        "</div></section>"
    )
    if payload["scatters"]:
        sections.append(
            '<section id="sensitivity"><h2>Sensitivity</h2><div class="plots">'
            f"{divs('scatters')}</div></section>"
        )
    if payload["history"]:
        sections.append(
            f'<section id="tuning"><h2>Tuning history</h2><div class="plots">{divs("history")}'
            "</div></section>"
        )
    sections.append(
        f'<section id="manifest"><h2>Batch</h2><table class="kv">{manifest_rows}</table></section>'
    )
    sections.append(
        '<section id="reproducibility"><h2>Reproducibility</h2><table class="kv">'
        f"{vers_rows}</table></section>"
    )
    nav = "".join(
        f'<a href="#{s}">{t}</a>'
        for s, t, k in (
            ("tables", "Statistics", None),
            ("bands", "Bands", "bands"),
            ("boxes", "Spread", None),
            ("sensitivity", "Sensitivity", "scatters"),
            ("tuning", "Tuning", "history"),
            ("manifest", "Batch", None),
        )
        if k is None or payload[k]
    )
    return f"""{page_head(title, vers["armbench"])}
<body>
<header><h1>{esc(title)}</h1>
<p class="meta">{n_runs} runs · generated {esc(now)} by armbench {esc(vers["armbench"])}</p>
</header>
<nav>{nav}</nav>
<main>
{"".join(sections)}
</main>
<script type="application/json" id="armbench-batch">{script_json(payload)}</script>
<script>{_JS}</script>
</body>
</html>
"""


def write_batch_report(
    folder: str | Path,
    *,
    title: str | None = None,
    metric: str = "rms",
    out: str | Path | None = None,
) -> Path:
    """Write ``folder/report.html`` (or ``out/report.html``) for a batch folder (mc,
    sweep, tune or compare). The page is self-contained: it needs no data beside it."""
    folder = Path(folder)
    target = folder if out is None else Path(out)
    target.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(
        target / "report.html", render_batch_html(folder, title=title, metric=metric)
    )


def is_batch_folder(folder: str | Path) -> bool:
    """Whether ``folder`` is a batch folder (``batch.json`` of armbench.batch.store, or a
    comparison's ``comparison.parquet``) rather than a run or study folder."""
    d = Path(folder)
    return (d / "batch.json").is_file() or (d / "comparison.parquet").is_file()


def default_metric(folder: str | Path) -> str:
    """The metric a batch folder's report shows unless told: a tuning's objective metric
    (``rms:max`` -> ``rms``), else ``rms``."""
    d = Path(folder)
    manifests = [d / "batch.json", *sorted(d.glob("*/batch.json"))]
    for mf in manifests:
        if mf.is_file():
            try:
                doc = json.loads(mf.read_text(encoding="utf-8"))
            except ValueError:
                continue  # damaged: reading the folder names it
            objective = doc.get("objective") if isinstance(doc, dict) else None
            if isinstance(objective, str) and objective:
                return re.split(r"[:\[]", objective)[0].strip() or "rms"
    return "rms"
