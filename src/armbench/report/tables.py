"""Report tables: the standard comparison tables of a set of runs, the table format's check,
number formatting and the "best cell" rule.

A table is a dict ``{"title": str, "columns": [str], "rows": [[cell]], "best": [...]}``
where ``best`` has one entry per column, "min", "max" or None (a dict column -> "min"/"max"
works too); optional ``"caption"``. Numbers are shown with 4 significant digits
(:func:`format_cell`).

Every figure comes from :meth:`armbench.sim.result.Result.metrics`, which reads the run's
:class:`~armbench.sim.result.RunSummary` only, so a live result and the same result read back
from disk give identical tables. No table holds wall-clock time (that is
:mod:`armbench.sim.timing`'s, opt-in and labelled with the machine).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from armbench.sim.result import Result
from armbench.util.errors import ValidationError

__all__ = [
    "arm_groups",
    "as_number",
    "best_cells",
    "check_table",
    "format_cell",
    "metrics_tables",
]


def arm_groups(results: Mapping[str, Result]) -> list[tuple[str, list[str]]]:
    """The runs grouped by arm (the same joints, names and units), in order of first
    appearance: ``[(arm name, [labels])]``. Per-joint tables and plots are drawn per
    group, so a report over a 3-joint and a 6-joint arm has a table for each."""
    groups: dict[tuple[Any, ...], tuple[str, list[str]]] = {}
    for label, res in results.items():
        key = tuple((j["name"], j["unit"]) for j in res.joints)
        arm = (res.summary.robot if res.summary is not None else "") or f"{res.n} joints"
        groups.setdefault(key, (arm, []))[1].append(label)
    return list(groups.values())


def _total_energy(e: Any) -> float:
    """The electrical energy of all motors; NaN when no joint has a motor."""
    e = np.asarray(e, dtype=float)
    return math.nan if np.all(np.isnan(e)) else float(np.nansum(e))


def metrics_tables(
    results: Mapping[str, Result], *, skip: tuple[str, ...] = ()
) -> list[dict[str, Any]]:
    """The standard comparison tables of a set of runs (label -> Result): RMS, RSD and IA
    per joint (the SCORBOT paper's Table 6 indexes, Eqs. (12)-(14)), peak error,
    disturbance compensation time (Table 7, when a torque disturbance is among the events),
    and effort, energy and saturation. Runs on different arms get per-joint tables of
    their own (:func:`arm_groups`), titled with the arm's name. ``skip``: metrics a study
    reports by its own definition (``"compensation_time"``), so the report does not carry
    a second table of the same name with another definition."""
    if not results:
        return []
    m = {label: res.metrics() for label, res in results.items()}
    groups = arm_groups(results)
    tables = []
    for arm, labels in groups:
        first = results[labels[0]]
        info = first.joints
        joints = [j["name"] for j in info]
        unit = info[0]["unit"] if first.n else "rad"
        suffix = f" — {arm}" if len(groups) > 1 else ""
        per_joint = [
            ("rms", f"RMS tracking error [{unit}]", "min", "Eq. (12) of the SCORBOT paper."),
            ("rsd", "RSD (relative standard deviation)", "min", "Eq. (13)."),
            ("ia", "IA (Willmott's index of agreement)", "max", "Eq. (14); 1 is a perfect match."),
            ("max_abs", f"Peak error max |e| [{unit}]", "min", None),
        ]
        for key, title, best, caption in per_joint:
            tables.append(
                {
                    "title": title + suffix,
                    "columns": ["controller", *joints],
                    "rows": [[lb, *map(float, m[lb][key])] for lb in labels],
                    "best": [None, *([best] * len(joints))],
                    **({"caption": caption} if caption else {}),
                }
            )
        if "compensation_time" not in skip and any("compensation_time" in m[lb] for lb in labels):
            nan = [math.nan] * first.n
            tables.append(
                {
                    "title": "Disturbance compensation time [s]" + suffix,
                    "columns": ["controller", *joints],
                    "rows": [
                        [lb, *map(float, m[lb].get("compensation_time", nan))] for lb in labels
                    ],
                    "best": [None, *(["min"] * len(joints))],
                    "caption": "From the first torque disturbance until the error stays within "
                    "5 % of its peak deviation (armbench.analysis.metrics.compensation_time); "
                    "inf: not recovered within the run.",
                }
            )
    rows = [
        [
            lb,
            float(np.sum(m[lb]["iae"])),
            float(np.sum(m[lb]["effort"])),
            _total_energy(m[lb]["energy_J"]),
            100.0 * float(np.max(m[lb]["saturated_fraction"])),
        ]
        for lb in results
    ]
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
            "caption": "Effort is in the command's units (N^2 m^2 s or V^2 s). Energy: the "
            "motors' (a dash for an arm without motor models, driven in torque).",
        }
    )
    return tables


def check_table(tb: Any, i: int) -> dict[str, Any]:
    """``tb`` (the ``i``-th table) checked and normalised: title, columns, rows, best (a
    list, one entry per column), caption; ValidationError naming ``tables[i].<field>``."""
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


def as_number(v: Any) -> float | None:
    """A cell's numeric value (None for text, booleans and empty cells)."""
    if isinstance(v, bool) or v is None:
        return None
    if isinstance(v, int | float | np.integer | np.floating):
        return float(v)
    return None


def format_cell(v: Any) -> str:
    """A cell as text: 4 significant digits (more for a value just off +-1, so an index of
    0.99999 never reads as a perfect 1), integers whole, NaN as a dash, inf as the sign."""
    x = as_number(v)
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
    while text in ("1", "-1") and abs(x) != 1.0 and digits < 15:
        digits += 2
        text = f"{x:.{digits}g}"
    return text


def best_cells(table: Mapping[str, Any]) -> set[tuple[int, int]]:
    """(row, column) of the best cells of a checked table: per column marked "min"/"max",
    the finite numbers equal to the column's best (ties all marked)."""
    out: set[tuple[int, int]] = set()
    for c, b in enumerate(table["best"]):
        if b is None:
            continue
        vals = [(r, as_number(row[c])) for r, row in enumerate(table["rows"])]
        finite = [(r, x) for r, x in vals if x is not None and math.isfinite(x)]
        if not finite:
            continue
        target = min(x for _, x in finite) if b == "min" else max(x for _, x in finite)
        out.update((r, c) for r, x in finite if x == target)
    return out
