"""The report page: one self-contained HTML file (plotly.js, the style sheet and the
renderer inlined, so it works offline) with the metrics tables, zoomable plots of every
joint and signal, the scenario and the software versions.

The style sheet and the renderer are package data files (``assets/report.css``,
``assets/report.js``), read with :mod:`importlib.resources` (:func:`asset`).

Everything that comes from a scenario or a caller (names, labels, notes, descriptions) is
HTML-escaped, and the JSON embedded in the page has ``<``, ``>`` and ``&`` escaped, so no
string can close a ``<script>`` element or inject markup.
"""

from __future__ import annotations

import datetime as _dt
import html
import json
import math
import re
from collections.abc import Mapping, Sequence
from functools import cache, lru_cache
from importlib import resources
from typing import Any

import numpy as np

from armbench.report.figures import (
    COLORS,
    all_events,
    arm_motion,
    contact_signals,
    decimate,
    kinematic_arm,
    same_reference,
    signal_panels,
)
from armbench.report.tables import (
    arm_groups,
    as_number,
    best_cells,
    check_table,
    format_cell,
    metrics_tables,
)
from armbench.sim.result import Result, RunSummary, jsonable, software_versions
from armbench.sim.timing import machine
from armbench.util.errors import ValidationError

__all__ = [
    "MAX_POINTS",
    "asset",
    "notes_html",
    "render_html",
    "scenario_doc",
    "short_text",
    "table_html",
    "versions",
]

MAX_POINTS = 2000  # per trace in the HTML plots; the Parquet keeps every sample

esc = html.escape

_BULLET = re.compile(r"^\s*[-*] ")


@cache
def asset(name: str) -> str:
    """The text of a package data file in ``armbench/report/assets`` (``report.css``,
    ``report.js``), made safe to inline: it cannot close its own element."""
    path = resources.files("armbench.report").joinpath("assets", name)
    if not path.is_file():
        raise ValidationError("report", f"package data file assets/{name} is missing")
    text = path.read_text(encoding="utf-8")
    return text.replace("</script", "<\\/script").replace("</style", "<\\/style")


def versions() -> dict[str, str]:
    """Software versions (:func:`armbench.sim.result.software_versions`, plus plotly and
    matplotlib, which draw the report) and the machine (:func:`armbench.sim.timing.machine`),
    for the report's reproducibility section."""
    out = dict(software_versions())
    for mod in ("plotly", "matplotlib"):
        try:
            out[mod] = str(getattr(__import__(mod), "__version__", "?"))
        except Exception:
            out[mod] = "not installed"
    mc = machine()
    out["platform"] = mc["os"]
    out["machine"] = mc["arch"]
    out["cpu"] = mc["cpu"]
    out["cpu_count"] = mc["cpu_count"]
    return out


def table_html(tb: Mapping[str, Any], i: int) -> str:
    best = best_cells(tb)
    head = "".join(
        f'<th scope="col"{_best_attr(tb["best"][c])}>{esc(col)}</th>'
        for c, col in enumerate(tb["columns"])
    )
    body = []
    for r, row in enumerate(tb["rows"]):
        cells = []
        for c, v in enumerate(row):
            x = as_number(v)
            attrs = f' data-value="{esc(repr(x))}"' if x is not None else ""
            text = esc(format_cell(v))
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


def _inline(s: str) -> str:
    s = esc(s)
    s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
    return re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", s)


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


@lru_cache(maxsize=1)
def plotly_js() -> str:
    """plotly.js, inlined in every report (offline), safe inside a <script> element."""
    try:
        from plotly.offline import get_plotlyjs
    except ImportError as e:  # a declared dependency; say how to get it
        raise ValidationError(
            "report", "needs the plotly package for its plots (pip install plotly)"
        ) from e
    # never let the library text close its own <script> element
    return get_plotlyjs().replace("</script", "<\\/script")


def page_head(title: str, version: str) -> str:
    """The document start and <head> every armbench report shares: CSS and plotly inline."""
    esc = html.escape
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="armbench {esc(version)}">
<link rel="icon" href="data:,">
<title>{esc(title)}</title>
<style>{asset("report.css")}</style>
<script>{plotly_js()}</script>
</head>"""


def script_json(obj: Any) -> str:
    """JSON safe inside <script>: no "</script>", "<!--" or HTML entities can form."""
    text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    return (
        text.replace("<", "\\u003c")
        .replace(">", "\\u003e")
        .replace("&", "\\u0026")
        .replace("\u2028", "\\u2028")
        .replace("\u2029", "\\u2029")
    )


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
    """One plot per arm, joint and signal (:func:`~armbench.report.tables.arm_groups`:
    runs on different arms get their own panels)."""
    specs = []
    groups = arm_groups(results)
    for g, (_arm, labels) in enumerate(groups):
        runs = [results[k] for k in labels]
        joints = runs[0].joints
        one_ref = same_reference(runs)
        prefix = "plot" if g == 0 else f"plot-a{g}"
        group = {k: results[k] for k in labels}
        for j in range(runs[0].n):
            for attr, what, unit in signal_panels(group):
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
                        "id": f"{prefix}-j{j}-{attr}",
                        "group": g,
                        "joint": j,
                        "title": f"{joints[j]['name']}: {what}",
                        "ylabel": f"[{u}]",
                        "traces": traces,
                    }
                )
        specs += _contact_specs(prefix, g, labels, runs)
    return specs


def _contact_specs(prefix: str, g: int, labels: list[str], runs: list[Result]) -> list[dict]:
    """The contact panels of an arm's runs (:func:`~armbench.report.figures.contact_signals`):
    the normal force with the sensor's reading dashed, and the penetration; "joint" None."""
    force, depth = [], []
    for k, (label, res) in enumerate(zip(labels, runs, strict=True)):
        sig = contact_signals(res)
        if sig is None:
            continue
        color = COLORS[k % len(COLORS)]
        for key, name, dash in (("F_n", label, "solid"), ("F_meas_n", f"{label} sensor", "dash")):
            idx = decimate(sig[key], MAX_POINTS)
            force.append({"name": name, "x": _rounded(res.t[idx]), "y": _rounded(sig[key][idx]),
                          "color": color, "dash": dash})  # fmt: skip
        idx = decimate(sig["depth"], MAX_POINTS)
        mm = _rounded(1e3 * sig["depth"][idx])
        depth.append({"name": label, "x": _rounded(res.t[idx]), "y": mm, "color": color,
                      "dash": "solid"})  # fmt: skip
    if not force:
        return []
    return [
        {"id": f"{prefix}-contact-force", "group": g, "joint": None,
         "title": "contact: normal force F . n (sensor dashed)", "ylabel": "[N]",
         "traces": force},
        {"id": f"{prefix}-contact-depth", "group": g, "joint": None,
         "title": "contact: penetration (> 0: in contact)", "ylabel": "[mm]", "traces": depth},
    ]  # fmt: skip


def _arm_specs(results: Mapping[str, Result], doc: Mapping[str, Any] | None) -> list[dict]:
    """One animated 3-D stick figure per run (:func:`~armbench.report.figures.arm_motion`),
    for the runs whose arm is known (:func:`~armbench.report.figures.kinematic_arm`)."""
    out = []
    cache: dict[tuple[str, int], Any] = {}
    for k, (label, res) in enumerate(results.items()):
        name = res.summary.robot if res.summary is not None else ""
        if res.arm is not None:  # the run's own stick figure
            robot = kinematic_arm(res, doc)
        else:  # a result stored before 0.3: look the arm up once per name
            key = (name, res.n)
            if key not in cache:
                cache[key] = kinematic_arm(res, doc)
            robot = cache[key]
        if robot is None:
            continue
        motion = arm_motion(res, robot)
        motion["t"] = _rounded(np.asarray(motion["t"]))
        for part in ("tool", "ref"):
            motion[part] = [_rounded(np.asarray(c), 5) for c in motion[part]]
        motion["arm"] = [[_rounded(np.asarray(c), 5) for c in fr] for fr in motion["arm"]]
        out.append(
            {
                "id": f"arm-{k}",
                "title": esc(f"{label}: {name or getattr(robot, 'name', '')}"),
                "color": COLORS[k % len(COLORS)],
                **motion,
            }
        )
    return out


def _kv_table(d: Mapping[str, Any], cls: str = "kv") -> str:
    rows = "".join(
        f"<tr><th scope='row'>{esc(str(k))}</th><td>{esc(short_text(v))}</td></tr>"
        for k, v in d.items()
    )
    return f'<table class="{cls}"><tbody>{rows}</tbody></table>'


def short_text(v: Any, depth: int = 0) -> str:
    if isinstance(v, dict):
        inner = ", ".join(f"{k} = {short_text(x, depth + 1)}" for k, x in v.items())
        return f"{{{inner}}}" if depth else inner
    if isinstance(v, list | tuple):
        items = [short_text(x, depth + 1) for x in v[:12]]
        if len(v) > 12:
            return f"[{', '.join(items)}, … ({len(v)} entries)]"
        return "[" + ", ".join(items) + "]"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def scenario_doc(scenario: Any) -> dict[str, Any] | None:
    """A resolved scenario document or summary as plain data (None when not given)."""
    if scenario is None:
        return None
    doc = getattr(scenario, "doc", None)
    if isinstance(doc, dict):
        return doc
    if isinstance(scenario, Mapping):
        return jsonable(dict(scenario))
    if hasattr(scenario, "controller") and hasattr(scenario, "robot"):
        return RunSummary.from_scenario(scenario).to_dict()
    raise ValidationError(
        "scenario", "must be a resolved scenario document (dict), a ScenarioSet or a Scenario"
    )


def _run_summaries(results: Mapping[str, Result]) -> dict[str, dict[str, Any]]:
    """Each run's summary (the same for a live and a stored result)."""
    return {lb: res.summary.to_dict() for lb, res in results.items() if res.summary is not None}


def _scenario_html(doc: dict[str, Any] | None, results: Mapping[str, Result]) -> str:
    parts = []
    if doc is not None and "controllers" in doc and "reference" in doc:
        from armbench.io.toml import dumps as dumps_toml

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
    tbls = [check_table(tb, i) for i, tb in enumerate(tbls)]
    doc = scenario_doc(scenario)
    specs = _plot_specs(results)
    events = all_events(results)
    for ev in events:
        ev["label"] = _event_label(ev)
    # trace names go through plotly's pseudo-HTML renderer: give it escaped text
    for sp in specs:
        sp["title"] = esc(sp["title"])
        for tr in sp["traces"]:
            tr["name"] = esc(tr["name"])
    arms = _arm_specs(results, doc)
    payload = {
        "plots": specs,
        "arms": arms,
        "events": [{k: v for k, v in ev.items() if k in ("t", "t_end", "label")} for ev in events],
    }
    groups = arm_groups(results)
    now = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    vers = versions()

    desc = (doc or {}).get("description") or ""
    plots_html = []
    for g, (arm, labels) in enumerate(groups):
        if len(groups) > 1:
            plots_html.append(f"<h3>{esc(arm)}: {esc(', '.join(labels))}</h3>")
        for j, jt in enumerate(results[labels[0]].joints):
            divs = "".join(
                f'<div class="plot" id="{esc(sp["id"])}"></div>'
                for sp in specs
                if sp["joint"] == j and sp["group"] == g
            )
            plots_html.append(
                f'<div class="joint"><h3>Joint {j}: {esc(jt["name"])}</h3>'
                f'<div class="plots">{divs}</div></div>'
            )
        contact = [sp for sp in specs if sp["joint"] is None and sp["group"] == g]
        if contact:
            divs = "".join(f'<div class="plot" id="{esc(sp["id"])}"></div>' for sp in contact)
            plots_html.append(
                f'<div class="joint"><h3>Contact</h3><div class="plots">{divs}</div></div>'
            )
    arms_html = ""
    if arms:
        divs = "".join(f'<div class="arm3d" id="{esc(a["id"])}"></div>' for a in arms)
        arms_html = (
            '<section id="motion"><h2>Arm motion</h2><p class="hint">The arm as a stick '
            "figure (link frames from forward kinematics), the reference path of the tool "
            "(dashed) and its actual path; press play or drag the time slider, drag to "
            f'rotate.</p><div class="arms">{divs}</div></section>'
        )
    tables_html = "\n".join(table_html(tb, i) for i, tb in enumerate(tbls)) or "<p>No tables.</p>"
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
    motion_link = '<a href="#motion">Arm motion</a>' if arms else ""
    return f"""{page_head(title, vers["armbench"])}
<body>
<header><h1>{esc(title)}</h1>
<p class="meta">{esc(desc)}{" — " if desc else ""}runs: {runs_line} · generated {esc(now)} by
armbench {esc(vers["armbench"])}</p></header>
<nav><a href="#tables">Tables</a><a href="#plots">Plots</a>{motion_link}
<a href="#scenario">Scenario</a><a href="#reproducibility">Reproducibility</a>{notes_link}</nav>
<main>
{notes_part}
<section id="tables"><h2>Metrics</h2>
<p class="hint">The best value of each column is marked (bold, green).</p>
{tables_html}</section>
<section id="plots"><h2>Plots</h2>
<p class="hint">Drag to zoom (the time axes of all plots follow), double-click to reset;
click a legend entry to hide a run. Dotted lines mark events.</p>
{"".join(plots_html)}</section>
{arms_html}
<section id="scenario"><h2>Scenario</h2>
{_scenario_html(doc, results)}</section>
<section id="reproducibility"><h2>Reproducibility</h2>
{_kv_table(vers)}</section>
{files_html}
</main>
<script type="application/json" id="armbench-data">{script_json(payload)}</script>
<script>{asset("report.js")}</script>
</body>
</html>
"""
