"""Report folders: write a report with its data beside it, read it back, rebuild it.

:func:`build_report` writes into a folder:

* ``report.html`` (:func:`armbench.report.html.render_html`);
* ``<run>/timeseries.parquet`` and ``result.json`` (:meth:`Result.save`: the full-rate data
  and the run's summary) and ``<run>/timeseries.csv``, one folder per run;
* ``figures/*.png`` (:mod:`armbench.report.figures`);
* ``report.json``: the title, notes, tables, scenario and run folders, from which
  :func:`rebuild` makes the report again.

A stored run is read back with :func:`armbench.result.load_result`, which returns the same
:class:`~armbench.result.RunSummary` the live run had: the rebuilt report is the same.

A *study result* is any object with ``name``, ``title``, ``results`` (label -> Result),
``tables`` and ``notes``; :func:`write_study` reports one.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import ValidationError
from ..io import atomic_write_text
from ..result import Result, jsonable, load_result
from .figures import start_figures
from .html import render_html, scenario_doc, short_text, versions
from .tables import check_table, metrics_tables

__all__ = ["MANIFEST", "REPORT", "StoredRun", "build_report", "load_run", "rebuild", "write_study"]

MANIFEST = "report.json"
REPORT = "report.html"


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
    doc = scenario_doc(scenario)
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
        finish_figures = start_figures(out / "figures", results, title=title)
    for label, res in results.items():
        folder = folders.get(label) or _slug(label, taken)
        runs.append({"label": label, "folder": folder})
        if data:
            dataclasses.replace(res, meta={**res.meta, "label": label}).save(out / folder)
            if csv:
                res.to_csv(out / folder / "timeseries.csv")
        for f in ("timeseries.parquet", "timeseries.csv"):
            if (out / folder / f).is_file():
                files.append(f"{folder}/{f}")
    if finish_figures is not None:
        files.extend(f"figures/{p.name}" for p in finish_figures())
    tbls = None if tables is None else [check_table(tb, i) for i, tb in enumerate(tables)]
    manifest = {
        "format": 1,
        "title": title,
        "notes": notes,
        "tables": jsonable(tbls) if tbls is not None else None,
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
        return "\n".join(f"- {k}: {short_text(jsonable(v))}" for k, v in notes.items())
    return str(notes)
