"""Reports: one self-contained HTML file per set of runs, with the data and PNG figures
beside it.

:func:`build_report` writes into a folder:

* ``report.html``: zoomable plots (plotly.js, inlined, so the file works offline) of every
  joint: reference vs actual, error, motor voltage, torque and current, each with every
  run, events as vertical lines; the metrics tables with the best value of each column
  marked; the scenario; the software versions and machine, for reproducibility;
* ``<run>/timeseries.parquet`` and ``result.json`` (:meth:`Result.save`, the full-rate
  data) and ``<run>/timeseries.csv``, one folder per run;
* ``figures/*.png`` (:mod:`armbench.figures`);
* ``report.json``: the title, notes, tables, scenario and run folders, from which
  :func:`rebuild` makes the report again.

A table is a dict ``{"title": str, "columns": [str], "rows": [[cell]], "best": [...]}``
where ``best`` has one entry per column, "min", "max" or None (a dict column -> "min"/"max"
works too); optional ``"caption"``. Numbers are shown with 4 significant digits and carry
their full value in ``data-value``.

Everything that comes from a scenario or a caller (names, labels, notes, descriptions) is
HTML-escaped, and the JSON embedded in the page has ``<``, ``>`` and ``&`` escaped, so no
string can close a ``<script>`` element or inject markup.

A *study result* is any object with ``name``, ``title``, ``results`` (label -> Result),
``tables`` and ``notes``; :func:`write_study` reports one.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import html
import json
import math
import os
import platform
import re
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ValidationError
from .figures import COLORS, _all_events, _same_reference, decimate, joint_info, signal_panels
from .io import atomic_write_text
from .result import Result, _jsonable, load_result, scenario_summary

__all__ = [
    "MANIFEST",
    "build_report",
    "load_run",
    "metrics_tables",
    "rebuild",
    "render_html",
    "versions",
    "write_study",
]

MANIFEST = "report.json"
REPORT = "report.html"
MAX_POINTS = 2000  # per trace in the HTML plots; the Parquet keeps every sample

esc = html.escape


# --------------------------------------------------------------------------- tables


def _per_joint_metric(results: Mapping[str, Result]) -> dict[str, dict[str, np.ndarray]]:
    out = {}
    for label, res in results.items():
        t_dist = None
        if res.scenario is None:
            for ev in (res.meta.get("scenario") or {}).get("events", []) or []:
                if isinstance(ev, dict) and ev.get("kind") in ("torque_step", "torque_pulse"):
                    t_dist = float(ev["t"])
                    break
        out[label] = res.metrics(t_disturbance=t_dist)
    return out


def metrics_tables(results: Mapping[str, Result]) -> list[dict[str, Any]]:
    """The standard comparison tables of a set of runs (label -> Result): RMS, RSD and IA
    per joint (the SCORBOT paper's Table 6 indexes), peak error, disturbance compensation
    time (Table 7, when a torque disturbance is among the events), and effort, energy,
    saturation and controller compute time."""
    if not results:
        return []
    m = _per_joint_metric(results)
    labels = list(results)
    first = results[labels[0]]
    joints = [j["name"] for j in joint_info(first)]
    unit = joint_info(first)[0]["unit"] if first.n else "rad"
    per_joint = [
        ("rms", f"RMS tracking error [{unit}]", "min", "Eq. (12) of the SCORBOT paper."),
        ("rsd", "RSD (relative standard deviation)", "min", "Eq. (13)."),
        ("ia", "IA (Willmott's index of agreement)", "max", "Eq. (14); 1 is a perfect match."),
        ("max_abs", f"Peak error max |e| [{unit}]", "min", None),
    ]
    tables = []
    for key, title, best, caption in per_joint:
        tables.append(
            {
                "title": title,
                "columns": ["controller", *joints],
                "rows": [[lb, *map(float, m[lb][key])] for lb in labels],
                "best": [None, *([best] * len(joints))],
                **({"caption": caption} if caption else {}),
            }
        )
    if any("compensation_time" in m[lb] for lb in labels):
        nan = [math.nan] * first.n
        tables.append(
            {
                "title": "Disturbance compensation time [s]",
                "columns": ["controller", *joints],
                "rows": [[lb, *map(float, m[lb].get("compensation_time", nan))] for lb in labels],
                "best": [None, *(["min"] * len(joints))],
                "caption": "From the first torque disturbance until the error stays within "
                "5 % of its peak deviation (armbench.metrics.compensation_time); "
                "inf: not recovered within the run.",
            }
        )
    rows = []
    for lb in labels:
        rows.append(
            [
                lb,
                float(np.sum(m[lb]["iae"])),
                float(np.sum(m[lb]["effort"])),
                float(np.sum(m[lb]["energy_J"])),
                100.0 * float(np.max(m[lb]["saturated_fraction"])),
            ]
        )
    tables.append(
        {
            "title": "Effort and energy",
            "columns": [
                "controller",
                "IAE, all joints",
                "effort int u^2 dt",
                "electrical energy [J]",
                "saturated [% of samples, worst joint]",
            ],
            "rows": rows,
            "best": [None, "min", "min", "min", "min"],
            "caption": "Effort is in the command's units (N^2 m^2 s or V^2 s).",
        }
    )
    return tables


def _check_table(tb: Any, i: int) -> dict[str, Any]:
    where = f"tables[{i}]"
    if not isinstance(tb, Mapping):
        raise ValidationError(where, "must be a dict with title, columns, rows, best")
    cols = tb.get("columns")
    rows = tb.get("rows")
    if not isinstance(cols, Sequence) or isinstance(cols, str) or not cols:
        raise ValidationError(f"{where}.columns", "must be a non-empty list of column names")
    if not isinstance(rows, Sequence) or isinstance(rows, str):
        raise ValidationError(f"{where}.rows", "must be a list of rows (lists)")
    for k, r in enumerate(rows):
        if isinstance(r, str) or not isinstance(r, Sequence) or len(r) != len(cols):
            raise ValidationError(
                f"{where}.rows[{k}]", f"must be a list of {len(cols)} cells (one per column)"
            )
    best = tb.get("best")
    if best is None:
        best = [None] * len(cols)
    elif isinstance(best, Mapping):
        unknown = [c for c in best if c not in cols]
        if unknown:
            raise ValidationError(f"{where}.best", f"unknown column(s) {unknown}")
        best = [best.get(c) for c in cols]
    if len(best) != len(cols):
        raise ValidationError(f"{where}.best", f"must have {len(cols)} entries (one per column)")
    for b in best:
        if b not in (None, "min", "max"):
            raise ValidationError(
                f"{where}.best", f"entries must be 'min', 'max' or None, got {b!r}"
            )
    return {
        "title": str(tb.get("title", "")),
        "columns": [str(c) for c in cols],
        "rows": [list(r) for r in rows],
        "best": list(best),
        "caption": str(tb.get("caption", "") or ""),
    }


def _num(v: Any) -> float | None:
    if isinstance(v, bool) or v is None:
        return None
    if isinstance(v, int | float | np.integer | np.floating):
        return float(v)
    return None


def _fmt(v: Any) -> str:
    x = _num(v)
    if x is None:
        if isinstance(v, bool):
            return "yes" if v else "no"
        return "" if v is None else str(v)
    if isinstance(v, int | np.integer):
        return str(int(v))
    if math.isnan(x):
        return "—"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    text = f"{x:.4g}"
    digits = 4
    # an index just below 1 (IA = 0.99999) must not read as a perfect 1
    while text in ("1", "-1") and abs(x) != 1.0 and digits < 15:
        digits += 2
        text = f"{x:.{digits}g}"
    return text


def best_cells(table: Mapping[str, Any]) -> set[tuple[int, int]]:
    """(row, column) of the best cells: per column marked "min"/"max", the finite
    numbers equal to the column's best (ties all marked)."""
    out: set[tuple[int, int]] = set()
    for c, b in enumerate(table["best"]):
        if b is None:
            continue
        vals = [(r, _num(row[c])) for r, row in enumerate(table["rows"])]
        finite = [(r, x) for r, x in vals if x is not None and math.isfinite(x)]
        if not finite:
            continue
        target = min(x for _, x in finite) if b == "min" else max(x for _, x in finite)
        out.update((r, c) for r, x in finite if x == target)
    return out


def _table_html(tb: Mapping[str, Any], i: int) -> str:
    best = best_cells(tb)
    head = "".join(
        f'<th scope="col"{_best_attr(tb["best"][c])}>{esc(col)}</th>'
        for c, col in enumerate(tb["columns"])
    )
    body = []
    for r, row in enumerate(tb["rows"]):
        cells = []
        for c, v in enumerate(row):
            x = _num(v)
            attrs = f' data-value="{esc(repr(x))}"' if x is not None else ""
            text = esc(_fmt(v))
            if (r, c) in best:
                cells.append(f'<td class="best"{attrs}><strong>{text}</strong></td>')
            elif x is not None:
                cells.append(f'<td class="num"{attrs}>{text}</td>')
            else:
                cells.append(f'<td class="label">{text}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    cap = f'<p class="caption">{esc(tb["caption"])}</p>' if tb.get("caption") else ""
    return (
        f'<div class="table-wrap"><h3 id="table-{i}">{esc(tb["title"])}</h3>{cap}'
        f'<table class="metrics" data-title="{esc(tb["title"])}"><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(body)}</tbody></table></div>"
    )


def _best_attr(b: str | None) -> str:
    return f' title="best: {b}imum" data-best="{b}"' if b else ""


# --------------------------------------------------------------------------- text


def _inline(s: str) -> str:
    s = esc(s)
    s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", s)


_BULLET = re.compile(r"^\s*[-*] ")


def notes_html(text: str) -> str:
    """Plain text / light markdown (paragraphs, ``- `` lists, ``#`` headings, `code`,
    **bold**) as escaped HTML."""
    out = []
    for block in re.split(r"\n\s*\n", str(text).strip()):
        lines = [ln.rstrip() for ln in block.splitlines() if ln.strip()]
        if not lines:
            continue
        if all(re.match(r"\s*[-*] ", ln) for ln in lines):
            items = "".join(f"<li>{_inline(_BULLET.sub('', ln))}</li>" for ln in lines)
            out.append(f"<ul>{items}</ul>")
        elif lines[0].startswith("#"):
            out.append(f"<h3>{_inline(lines[0].lstrip('#').strip())}</h3>")
            if lines[1:]:
                out.append(f"<p>{_inline(' '.join(lines[1:]))}</p>")
        else:
            out.append(f"<p>{_inline(' '.join(lines))}</p>")
    return "\n".join(out)


# --------------------------------------------------------------------------- environment


def versions() -> dict[str, str]:
    """Software versions and machine, for the report's reproducibility section."""
    import numpy

    import armbench

    out = {"armbench": armbench.__version__, "python": platform.python_version()}
    out["numpy"] = numpy.__version__
    for mod in ("scipy", "pinocchio", "numba", "plotly", "matplotlib"):
        try:
            m = __import__(mod)
            out[mod] = str(getattr(m, "__version__", "?"))
        except Exception:
            out[mod] = "not installed"
    out["platform"] = platform.platform()
    out["machine"] = platform.machine()
    out["cpu"] = _cpu_name() or platform.processor() or "unknown"
    out["cpu_count"] = str(os.cpu_count())
    return out


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


@lru_cache(maxsize=1)
def _plotly_js() -> str:
    try:
        from plotly.offline import get_plotlyjs
    except ImportError as e:  # a declared dependency; say how to get it
        raise ValidationError(
            "report", "needs the plotly package for its plots (pip install plotly)"
        ) from e
    # never let the library text close its own <script> element
    return get_plotlyjs().replace("</script", "<\\/script")


def _script_json(obj: Any) -> str:
    """JSON safe inside <script>: no "</script>", "<!--" or HTML entities can form."""
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    return (
        text.replace("<", "\\u003c")
        .replace(">", "\\u003e")
        .replace("&", "\\u0026")
        .replace("\u2028", "\\u2028")
        .replace("\u2029", "\\u2029")
    )


# --------------------------------------------------------------------------- plots


def _rounded(a: np.ndarray, digits: int = 6) -> list[float | None]:
    """Values with ``digits`` significant digits of the array's largest, for small JSON."""
    a = np.asarray(a, dtype=float)
    finite = np.isfinite(a)
    if not finite.any():
        return [None] * a.size
    big = float(np.max(np.abs(a[finite])))
    dec = digits - 1 - (int(math.floor(math.log10(big))) if big > 0 else 0)
    r = np.round(a, max(0, min(dec, 15)))
    out: list[float | None] = r.tolist()
    if not finite.all():
        out = [x if f else None for x, f in zip(out, finite.tolist(), strict=True)]
    return out


def _plot_specs(results: Mapping[str, Result]) -> list[dict[str, Any]]:
    labels = list(results)
    runs = [results[k] for k in labels]
    if not runs:
        return []
    joints = joint_info(runs[0])
    one_ref = _same_reference(runs)
    specs = []
    for j in range(runs[0].n):
        for attr, what, unit in signal_panels(results):
            traces = []
            if attr == "q":
                for k, (label, res) in enumerate(zip(labels, runs, strict=True)):
                    if k == 0 or not one_ref:
                        idx = decimate(res.q_ref[:, j], MAX_POINTS)
                        traces.append(
                            {
                                "name": "reference" if one_ref else f"{label} reference",
                                "x": _rounded(res.t[idx]),
                                "y": _rounded(res.q_ref[idx, j]),
                                "color": "#000000" if one_ref else COLORS[k % len(COLORS)],
                                "dash": "dash",
                            }
                        )
            for k, (label, res) in enumerate(zip(labels, runs, strict=True)):
                y = getattr(res, attr)[:, j]
                idx = decimate(y, MAX_POINTS)
                traces.append(
                    {
                        "name": label,
                        "x": _rounded(res.t[idx]),
                        "y": _rounded(y[idx]),
                        "color": COLORS[k % len(COLORS)],
                        "dash": "solid",
                    }
                )
            u = unit.format(unit=joints[j]["unit"])
            specs.append(
                {
                    "id": f"plot-j{j}-{attr}",
                    "joint": j,
                    "title": f"{joints[j]['name']}: {what}",
                    "ylabel": f"[{u}]",
                    "traces": traces,
                }
            )
    return specs


# --------------------------------------------------------------------------- scenario


def _kv_table(d: Mapping[str, Any], cls: str = "kv") -> str:
    rows = "".join(
        f"<tr><th scope='row'>{esc(str(k))}</th><td>{esc(_short(v))}</td></tr>"
        for k, v in d.items()
    )
    return f'<table class="{cls}"><tbody>{rows}</tbody></table>'


def _short(v: Any, depth: int = 0) -> str:
    if isinstance(v, dict):
        inner = ", ".join(f"{k} = {_short(x, depth + 1)}" for k, x in v.items())
        return f"{{{inner}}}" if depth else inner
    if isinstance(v, list | tuple):
        items = [_short(x, depth + 1) for x in v[:12]]
        if len(v) > 12:
            return f"[{', '.join(items)}, … ({len(v)} entries)]"
        return "[" + ", ".join(items) + "]"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _scenario_doc(scenario: Any) -> dict[str, Any] | None:
    """A resolved scenario document or summary as plain data (None when not given)."""
    if scenario is None:
        return None
    doc = getattr(scenario, "doc", None)
    if isinstance(doc, dict):
        return doc
    if isinstance(scenario, Mapping):
        return _jsonable(dict(scenario))
    if hasattr(scenario, "controller") and hasattr(scenario, "robot"):
        return _jsonable(scenario_summary(scenario))
    raise ValidationError(
        "scenario", "must be a resolved scenario document (dict), a ScenarioSet or a Scenario"
    )


def _run_summaries(results: Mapping[str, Result]) -> dict[str, dict[str, Any]]:
    out = {}
    for label, res in results.items():
        if res.scenario is not None and hasattr(res.scenario, "controller"):
            out[label] = _jsonable(scenario_summary(res.scenario))
        elif isinstance(res.meta.get("scenario"), dict):
            out[label] = res.meta["scenario"]
    return out


def _scenario_html(doc: dict[str, Any] | None, results: Mapping[str, Result]) -> str:
    parts = []
    if doc is not None and "controllers" in doc and "reference" in doc:
        from .scenario_file import dumps_toml

        top = {k: doc[k] for k in ("name", "description", "duration", "Ts", "seed") if k in doc}
        top["robot"] = doc.get("robot", {})
        top["reference"] = doc.get("reference", {})
        top["plant"] = doc.get("plant", {})
        top["sensors"] = doc.get("sensors", {})
        parts.append(_kv_table(top))
        evs = doc.get("events") or []
        if evs:
            parts.append("<h3>Events</h3>")
            parts.append(_kv_table({f"events[{i}]": e for i, e in enumerate(evs)}))
        parts.append("<h3>Controllers</h3>")
        rows = {c.get("label", c.get("name")): c for c in doc["controllers"]}
        parts.append(_kv_table(rows))
        try:
            toml_text = dumps_toml(doc)
        except TypeError:
            toml_text = json.dumps(doc, indent=2, default=str)
        parts.append(
            "<details><summary>Resolved scenario file (every default filled in)</summary>"
            f"<pre>{esc(toml_text)}</pre></details>"
        )
    elif doc is not None:
        parts.append(_kv_table(doc))
    runs = _run_summaries(results)
    if runs:
        inner = "".join(f"<h4>{esc(lb)}</h4>{_kv_table(s)}" for lb, s in runs.items())
        if doc is not None:  # the document above says it all; keep these folded
            parts.append(
                f"<details><summary>Each run as stored with its result</summary>{inner}</details>"
            )
        else:
            parts.append(f"<h3>Runs</h3>{inner}")
    return "\n".join(parts) if parts else "<p>No scenario description was recorded.</p>"


# --------------------------------------------------------------------------- page

_CSS = """
:root { --fg: #1d2329; --muted: #5b6670; --line: #d5dbe1; --accent: #1f5fa8; --best: #e3f4e1; }
* { box-sizing: border-box; }
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: var(--fg);
  margin: 0; background: #fafbfc; }
header { background: #16324f; color: #fff; padding: 18px 28px; }
header h1 { margin: 0 0 4px; font-size: 22px; }
header .meta { color: #c9d6e3; font-size: 13px; margin: 0; }
nav { position: sticky; top: 0; z-index: 10; background: #fff; border-bottom: 1px solid var(--line);
  padding: 6px 28px; font-size: 14px; }
nav a { color: var(--accent); margin-right: 18px; text-decoration: none; }
main { padding: 8px 28px 40px; max-width: 1500px; }
section { margin-top: 22px; scroll-margin-top: 40px; }
h3 { scroll-margin-top: 40px; }
h2 { font-size: 19px; border-bottom: 2px solid var(--line); padding-bottom: 4px; }
h3 { font-size: 16px; margin: 18px 0 6px; }
h4 { font-size: 14px; margin: 12px 0 4px; }
.caption { color: var(--muted); font-size: 13px; margin: 0 0 6px; }
.table-wrap { overflow-x: auto; }
table { border-collapse: collapse; background: #fff; font-size: 14px; }
table.metrics th, table.metrics td { border: 1px solid var(--line); padding: 4px 10px; }
table.metrics thead th { background: #eef2f6; text-align: center; }
table.metrics td.num, table.metrics td.best { text-align: right;
  font-variant-numeric: tabular-nums; }
table.metrics td.best { background: var(--best); }
table.kv th { text-align: left; vertical-align: top; padding: 3px 14px 3px 0; color: var(--muted);
  font-weight: 600; white-space: nowrap; }
table.kv td { padding: 3px 0; word-break: break-word; }
.joint { margin-top: 10px; }
.plots { display: grid; grid-template-columns: repeat(auto-fill, minmax(560px, 1fr)); gap: 10px; }
.plot { height: 360px; background: #fff; border: 1px solid var(--line); border-radius: 4px; }
pre { background: #fff; border: 1px solid var(--line); padding: 10px; overflow-x: auto;
  font-size: 12.5px; }
code { background: #eef2f6; padding: 0 3px; border-radius: 3px; }
.hint { color: var(--muted); font-size: 13px; }
"""

_JS = """
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("armbench-data").textContent);
  var shapes = [], notes = [];
  data.events.forEach(function (ev) {
    var line = {color: "rgba(60,60,60,0.75)", width: 1.2, dash: "dot"};
    if (ev.t_end !== undefined && ev.t_end > ev.t) {
      shapes.push({type: "rect", xref: "x", yref: "paper", x0: ev.t, x1: ev.t_end, y0: 0, y1: 1,
                   fillcolor: "rgba(120,120,120,0.12)", line: {width: 0}, layer: "below"});
    }
    shapes.push({type: "line", xref: "x", yref: "paper", x0: ev.t, x1: ev.t, y0: 0, y1: 1,
                 line: line});
    notes.push({x: ev.t, xref: "x", y: 1, yref: "paper", text: ev.label, showarrow: false,
                xanchor: "left", yanchor: "top", font: {size: 10, color: "#444"}});
  });
  var divs = [];
  var syncing = false;
  data.plots.forEach(function (p) {
    var div = document.getElementById(p.id);
    var traces = p.traces.map(function (tr) {
      return {x: tr.x, y: tr.y, name: tr.name, type: "scatter", mode: "lines",
              line: {color: tr.color, width: 1.4, dash: tr.dash}, hoverlabel: {namelength: -1}};
    });
    var layout = {
      title: {text: p.title, font: {size: 14}, x: 0.01, xanchor: "left"},
      margin: {l: 62, r: 14, t: 36, b: 70},
      xaxis: {title: {text: "t [s]"}, zeroline: false},
      yaxis: {title: {text: p.ylabel}, zeroline: false},
      legend: {orientation: "h", x: 0, y: -0.22, yanchor: "top", font: {size: 11}},
      hovermode: "x",
      shapes: shapes, annotations: notes,
      paper_bgcolor: "#fff", plot_bgcolor: "#fff"
    };
    Plotly.newPlot(div, traces, layout, {responsive: true, displaylogo: false});
    divs.push(div);
  });
  // zooming the time axis of one plot zooms them all, to compare at the same instants
  divs.forEach(function (div) {
    div.on("plotly_relayout", function (ev) {
      if (syncing) { return; }
      var upd = {};
      if (ev["xaxis.range[0]"] !== undefined) {
        upd = {"xaxis.range": [ev["xaxis.range[0]"], ev["xaxis.range[1]"]]};
      } else if (ev["xaxis.autorange"]) {
        upd = {"xaxis.autorange": true};
      } else { return; }
      syncing = true;
      Promise.all(divs.filter(function (d) { return d !== div; })
        .map(function (d) { return Plotly.relayout(d, upd); }))
        .then(function () { syncing = false; }, function () { syncing = false; });
    });
  });
  document.body.setAttribute("data-rendered", String(divs.length));
})();
"""


def _event_label(ev: Mapping[str, Any]) -> str:
    kind = str(ev.get("kind", "event"))
    bits = [kind.replace("_", " ")]
    if "joint" in ev:
        bits.append(f"j{ev['joint']}")
    if "torque" in ev:
        bits.append(f"{float(ev['torque']):g} N m")
    if "mass" in ev:
        bits.append(f"{float(ev['mass']):g} kg")
    return esc(" ".join(bits))


def render_html(
    results: Mapping[str, Result],
    *,
    title: str,
    tables: Sequence[Mapping[str, Any]] | None = None,
    scenario: Any = None,
    notes: str = "",
    files: Sequence[str] = (),
) -> str:
    """The report page as one string (see :func:`build_report`)."""
    if not isinstance(results, Mapping) or not results:
        raise ValidationError("results", "must be a non-empty dict label -> Result")
    for label, res in results.items():
        if not isinstance(res, Result):
            raise ValidationError(f"results[{label!r}]", "must be an armbench Result")
    tbls = metrics_tables(results) if tables is None else list(tables)
    tbls = [_check_table(tb, i) for i, tb in enumerate(tbls)]
    doc = _scenario_doc(scenario)
    specs = _plot_specs(results)
    events = _all_events(results)
    for ev in events:
        ev["label"] = _event_label(ev)
    # trace names go through plotly's pseudo-HTML renderer: give it escaped text
    for sp in specs:
        sp["title"] = esc(sp["title"])
        for tr in sp["traces"]:
            tr["name"] = esc(tr["name"])
    payload = {
        "plots": specs,
        "events": [{k: v for k, v in ev.items() if k in ("t", "t_end", "label")} for ev in events],
    }
    first = next(iter(results.values()))
    joints = joint_info(first)
    now = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    vers = versions()

    desc = (doc or {}).get("description") or ""
    plots_html = []
    for j, jt in enumerate(joints):
        divs = "".join(
            f'<div class="plot" id="{esc(sp["id"])}"></div>' for sp in specs if sp["joint"] == j
        )
        plots_html.append(
            f'<div class="joint"><h3>Joint {j}: {esc(jt["name"])}</h3>'
            f'<div class="plots">{divs}</div></div>'
        )
    tables_html = "\n".join(_table_html(tb, i) for i, tb in enumerate(tbls)) or "<p>No tables.</p>"
    files_html = ""
    if files:
        items = "".join(f'<li><a href="{esc(f)}">{esc(f)}</a></li>' for f in files)
        files_html = (
            '<section id="files"><h2>Files</h2><p class="hint">Beside this report (full-rate '
            f"data; the plots above are decimated to about {MAX_POINTS} points per trace):"
            f"</p><ul>{items}</ul></section>"
        )
    notes_part = (
        f'<section id="notes"><h2>Notes</h2>{notes_html(notes)}</section>' if notes.strip() else ""
    )
    runs_line = ", ".join(esc(k) for k in results)
    notes_link = '<a href="#notes">Notes</a>' if notes_part else ""
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="armbench {esc(vers["armbench"])}">
<link rel="icon" href="data:,">
<title>{esc(title)}</title>
<style>{_CSS}</style>
<script>{_plotly_js()}</script>
</head>
<body>
<header><h1>{esc(title)}</h1>
<p class="meta">{esc(desc)}{" — " if desc else ""}runs: {runs_line} · generated {esc(now)} by
armbench {esc(vers["armbench"])}</p></header>
<nav><a href="#tables">Tables</a><a href="#plots">Plots</a><a href="#scenario">Scenario</a>
<a href="#reproducibility">Reproducibility</a>{notes_link}</nav>
<main>
{notes_part}
<section id="tables"><h2>Metrics</h2>
<p class="hint">The best value of each column is marked (bold, green).</p>
{tables_html}</section>
<section id="plots"><h2>Plots</h2>
<p class="hint">Drag to zoom (the time axes of all plots follow), double-click to reset;
click a legend entry to hide a run. Dotted lines mark events.</p>
{"".join(plots_html)}</section>
<section id="scenario"><h2>Scenario</h2>
{_scenario_html(doc, results)}</section>
<section id="reproducibility"><h2>Reproducibility</h2>
{_kv_table(vers)}</section>
{files_html}
</main>
<script type="application/json" id="armbench-data">{_script_json(payload)}</script>
<script>{_JS}</script>
</body>
</html>
"""


# --------------------------------------------------------------------------- folders


def _slug(label: str, taken: set[str]) -> str:
    s = re.sub(r"[^A-Za-z0-9._-]+", "-", label).strip("-.") or "run"
    s = s[:60]
    base, k = s, 2
    while s.lower() in taken or s in ("figures",):
        s = f"{base}-{k}"
        k += 1
    taken.add(s.lower())
    return s


def build_report(
    out_dir: str | os.PathLike[str],
    results: Mapping[str, Result],
    *,
    title: str,
    tables: Sequence[Mapping[str, Any]] | None = None,
    scenario: Any = None,
    notes: str = "",
    data: bool = True,
    figures: bool = True,
    csv: bool = True,
) -> Path:
    """Write the report of ``results`` (label -> Result) into ``out_dir`` and return the
    path of ``report.html``.

    tables: the tables to show (None: :func:`metrics_tables`); scenario: the resolved
    scenario document (a dict, or a :class:`~armbench.scenario_file.ScenarioSet` or a
    Scenario) shown in the report; notes: plain text or light markdown. data: also save
    each run (Parquet + ``result.json``, and CSV when ``csv``) in a subfolder; figures:
    also write ``figures/*.png``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not isinstance(results, Mapping) or not results:
        raise ValidationError("results", "must be a non-empty dict label -> Result")
    doc = _scenario_doc(scenario)
    manifest_path = out / MANIFEST
    folders: dict[str, str] = {}
    if manifest_path.is_file():  # rebuilding in place: keep the existing folders
        try:
            old = json.loads(manifest_path.read_text(encoding="utf-8"))
            folders = {r["label"]: r["folder"] for r in old.get("runs", [])}
        except (ValueError, KeyError, TypeError):
            folders = {}
    taken = {f.lower() for f in folders.values()}
    files: list[str] = []
    runs = []
    finish_figures = None
    if figures:  # drawn in the background while the data are written
        from .figures import start_figures

        finish_figures = start_figures(out / "figures", results, title=title)
    for label, res in results.items():
        folder = folders.get(label) or _slug(label, taken)
        runs.append({"label": label, "folder": folder})
        if data:
            meta = {**res.meta, "label": label, "joints": joint_info(res)}
            dataclasses.replace(res, meta=meta).save(out / folder)
            if csv:
                res.to_csv(out / folder / "timeseries.csv")
        for f in ("timeseries.parquet", "timeseries.csv"):
            if (out / folder / f).is_file():
                files.append(f"{folder}/{f}")
    if finish_figures is not None:
        files.extend(f"figures/{p.name}" for p in finish_figures())
    tbls = None if tables is None else [_check_table(tb, i) for i, tb in enumerate(tables)]
    manifest = {
        "format": 1,
        "title": title,
        "notes": notes,
        "tables": _jsonable(tbls) if tbls is not None else None,
        "scenario": doc,
        "runs": runs,
        "created": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        "versions": versions(),
    }
    atomic_write_text(manifest_path, json.dumps(manifest, indent=2, allow_nan=True) + "\n")
    page = render_html(results, title=title, tables=tbls, scenario=doc, notes=notes, files=files)
    path = atomic_write_text(out / REPORT, page)
    for p in (path, manifest_path):  # temp files are created private; a report is to share
        os.chmod(p, 0o644)
    return path


@dataclasses.dataclass
class StoredRun:
    """What :func:`load_run` reads back from a report folder."""

    title: str
    notes: str
    tables: list[dict[str, Any]] | None
    scenario: dict[str, Any] | None
    results: dict[str, Result]


def load_run(result_dir: str | os.PathLike[str]) -> StoredRun:
    """Read a folder written by :func:`build_report` (or any folder whose subfolders hold
    saved results: each becomes a run labelled by its folder name)."""
    d = Path(result_dir)
    if not d.is_dir():
        raise ValidationError("result_dir", f"no such folder: {d}")
    manifest: dict[str, Any] = {}
    mp = d / MANIFEST
    if mp.is_file():
        try:
            manifest = json.loads(mp.read_text(encoding="utf-8"))
        except ValueError as e:
            raise ValidationError(str(mp), f"is not valid JSON: {e}") from e
    results: dict[str, Result] = {}
    if manifest.get("runs"):
        for r in manifest["runs"]:
            results[str(r["label"])] = load_result(d / str(r["folder"]))
    else:
        for sub in sorted(p for p in d.iterdir() if p.is_dir()):
            if (sub / "timeseries.parquet").is_file():
                res = load_result(sub)
                results[str(res.meta.get("label") or sub.name)] = res
        if (d / "timeseries.parquet").is_file():
            results[d.name] = load_result(d)
    if not results:
        raise ValidationError("result_dir", f"{d} holds no saved results (no */timeseries.parquet)")
    return StoredRun(
        title=str(manifest.get("title") or d.name),
        notes=str(manifest.get("notes") or ""),
        tables=manifest.get("tables"),
        scenario=manifest.get("scenario"),
        results=results,
    )


def rebuild(
    result_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    figures: bool = True,
) -> Path:
    """Rebuild the report of a stored result folder (into ``out_dir``, default the folder
    itself); the data are read, not rewritten, when rebuilding in place."""
    run = load_run(result_dir)
    target = Path(result_dir) if out_dir is None else Path(out_dir)
    in_place = target.resolve() == Path(result_dir).resolve()
    return build_report(
        target,
        run.results,
        title=run.title,
        tables=run.tables,
        scenario=run.scenario,
        notes=run.notes,
        data=not in_place,
        figures=figures,
    )


def write_study(
    out_dir: str | os.PathLike[str], study: Any, *, figures: bool = True, csv: bool = True
) -> Path:
    """Report a study result (``name``, ``title``, ``results``, ``tables``, ``notes``): its
    own tables first, then the standard metrics tables. A missing title falls back to the
    name, missing tables to none, and notes given as a dict are listed as ``key: value``."""
    for attr in ("name", "results"):
        if not hasattr(study, attr):
            raise ValidationError("study", f"a study result needs the attribute {attr!r}")
    results = dict(study.results)
    own = getattr(study, "tables", None)
    own = [] if own is None or callable(own) else list(own)
    tables = [*own, *metrics_tables(results)]
    return build_report(
        out_dir,
        results,
        title=str(getattr(study, "title", None) or study.name),
        tables=tables,
        scenario=getattr(study, "scenario", None),
        notes=_notes_text(getattr(study, "notes", "")),
        figures=figures,
        csv=csv,
    )


def _notes_text(notes: Any) -> str:
    if notes is None:
        return ""
    if isinstance(notes, Mapping):
        return "\n".join(f"- {k}: {_short(_jsonable(v))}" for k, v in notes.items())
    return str(notes)
