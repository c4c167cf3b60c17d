"""Report folders: write a report with its data beside it, read it back, rebuild it.

:func:`build_report` writes into a folder:

* ``report.html`` (:func:`armbench.report.html.render_html`);
* ``<run>/timeseries.parquet`` and ``result.json`` (:meth:`Result.save`: the full-rate data
  and the run's summary), and ``<run>/timeseries.csv`` on request, one folder per run;
* ``figures/*.png`` (:mod:`armbench.report.figures`);
* ``report.json``: the title, notes, tables, scenario and run folders, from which
  :func:`rebuild` makes the report again;
* ``status.json``: whether the folder is complete. It is written first (``"writing"``),
  again when the work is interrupted or fails (``"interrupted"``, ``"failed"``, with the
  reason) and last, atomically, when every file is in place (``"complete"``).
  :func:`load_run` refuses a folder that is not complete unless ``allow_incomplete``;
  a folder without one (older armbench, or assembled by hand) is read as it is.

A stored run is read back with :func:`armbench.sim.result.load_result`, which returns the same
:class:`~armbench.sim.result.RunSummary` the live run had: the rebuilt report is the same.

A *study result* is any object with ``name``, ``title``, ``results`` (label -> Result),
``tables`` and ``notes``; :func:`write_study` reports one.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import os
import re
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from armbench.report.figures import start_figures
from armbench.report.html import render_html, scenario_doc, short_text, versions
from armbench.report.tables import check_table, metrics_tables
from armbench.sim.result import Result, jsonable, load_result
from armbench.util.atomic import atomic_write_text
from armbench.util.errors import IncompleteResultError, Interrupted, ValidationError
from armbench.util.lock import refuse_links

__all__ = [
    "MANIFEST",
    "REPORT",
    "STATUS",
    "StoredRun",
    "build_report",
    "check_out_dir",
    "folder_status",
    "incomplete_reason",
    "load_run",
    "rebuild",
    "write_study",
]

MANIFEST = "report.json"
REPORT = "report.html"
STATUS = "status.json"


# --------------------------------------------------------------------------- completion


def _write_status(out: Path, state: str, reason: str = "", runs: Sequence[str] = ()) -> None:
    doc = {
        "format": 1,
        "complete": state == "complete",
        "state": state,
        "reason": reason,
        "runs": list(runs),
        "updated": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
    }
    p = atomic_write_text(out / STATUS, json.dumps(doc, indent=2) + "\n")
    os.chmod(p, 0o644)


def _read_object(path: Path) -> dict[str, Any]:
    """The JSON object in ``path``; ValidationError naming the file and what is wrong."""
    try:
        doc = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as e:
        raise ValidationError(str(path), f"damaged: not UTF-8 text (at byte {e.start})") from None
    except ValueError as e:
        raise ValidationError(str(path), f"damaged: not valid JSON ({e})") from None
    except OSError as e:
        raise ValidationError(str(path), f"cannot be read: {e.strerror or e}") from None
    if not isinstance(doc, dict):
        raise ValidationError(str(path), f"must hold a JSON object, got {type(doc).__name__}")
    return doc


def folder_status(result_dir: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The folder's ``status.json`` (``complete``, ``state``, ``reason``, ``runs``), or
    None for a folder without one."""
    p = Path(result_dir) / STATUS
    if not p.is_file():
        return None
    doc = _read_object(p)
    if not isinstance(doc.get("complete"), bool):
        raise ValidationError(str(p), "damaged: 'complete' must be true or false")
    return doc


def incomplete_reason(result_dir: str | os.PathLike[str]) -> str | None:
    """Why the folder is not complete (its state and reason), or None when it is (or
    has no status: older or hand-made folders)."""
    st = folder_status(result_dir)
    if st is None or st["complete"]:
        return None
    state = str(st.get("state") or "incomplete")
    reason = str(st.get("reason") or "")
    if state == "writing":
        return "it was being written and never finished (the process was stopped or is running)"
    return f"{state}: {reason}" if reason else state


def check_out_dir(path: str | os.PathLike[str], field: str = "--out") -> Path:
    """``path`` as an output folder, checked before any work: ValidationError naming
    ``field`` when it or a folder above it is a file."""
    p = Path(path)
    for q in (p, *p.parents):
        if q.exists() and not q.is_dir():
            what = "is a file" if q == p else f"lies under {q}, a file"
            raise ValidationError(field, f"{p} {what}, not a folder")
        if q.exists():
            break
    return p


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
    csv: bool = False,
    data_folders: Mapping[str, str] | None = None,
    incomplete: str = "",
    extra_figures: Mapping[str, Any] | None = None,
) -> Path:
    """Write the report of ``results`` (label -> Result) into ``out_dir`` and return the
    path of ``report.html``.

    tables: the tables to show (None: :func:`metrics_tables`); scenario: the resolved
    scenario document (a dict, or a :class:`~armbench.io.scenarios.ScenarioSet` or a
    Scenario) shown in the report; notes: plain text or light markdown. data: also save
    each run (Parquet + ``result.json``, and CSV when ``csv``: several times the Parquet's
    size, so opt-in) in a subfolder; figures: also write ``figures/*.png``. data_folders: where
    each run's data already are, relative to ``out_dir`` (a report of data stored
    elsewhere, with ``data=False``: data_folders; the report links to them, copying nothing).
    incomplete: why the runs are not all there (a report of an incomplete folder): said
    at the top of the page, and the folder stays marked incomplete. extra_figures: name ->
    a matplotlib Figure (or the path of an image) of a study's own, written as
    ``figures/study-<name>.png`` (with ``figures``) and listed with the other files.

    ``status.json`` says "writing" while this works and "complete" once every file is in
    place; an interrupt (Ctrl-C) or an error on the way ends the figure workers, marks the
    folder "interrupted" or "failed" and is raised again.
    """
    out = check_out_dir(out_dir, "out_dir")
    out.mkdir(parents=True, exist_ok=True)
    if not isinstance(results, Mapping) or not results:
        raise ValidationError("results", "must be a non-empty dict label -> Result")
    _write_status(out, "writing")
    started: list[Any] = []  # the figure workers, to end on an interrupt
    try:
        path, runs = _build(
            out,
            results,
            title,
            tables,
            scenario,
            notes,
            data,
            figures,
            csv,
            data_folders,
            incomplete,
            started,
            extra_figures,
        )
    except BaseException as e:
        for f in started:
            cancel = getattr(f, "cancel", None)
            if callable(cancel):
                cancel()
        interrupted = isinstance(e, KeyboardInterrupt)
        what = "interrupted (Ctrl-C)" if interrupted else f"{type(e).__name__}: {e}"
        _write_status(out, "interrupted" if interrupted else "failed", f"{what} while writing")
        if interrupted:
            raise Interrupted(
                f"{out} is marked incomplete", signum=getattr(e, "signum", 2)
            ) from None
        raise
    if incomplete:
        _write_status(out, "incomplete", incomplete, [r["folder"] for r in runs])
    else:
        _write_status(out, "complete", "", [r["folder"] for r in runs])
    return path


def _build(
    out: Path,
    results: Mapping[str, Result],
    title: str,
    tables: Sequence[Mapping[str, Any]] | None,
    scenario: Any,
    notes: str,
    data: bool,
    figures: bool,
    csv: bool,
    data_folders: Mapping[str, str] | None,
    incomplete: str,
    started: list[Any],
    extra_figures: Mapping[str, Any] | None = None,
) -> tuple[Path, list[dict[str, str]]]:
    """The body of :func:`build_report`: (report path, the runs' label and folder)."""
    doc = scenario_doc(scenario)
    manifest_path = out / MANIFEST
    folders: dict[str, str] = {}
    if manifest_path.is_file():  # rebuilding in place: keep the existing folders
        try:
            old = json.loads(manifest_path.read_text(encoding="utf-8"))
            folders = {r["label"]: r["folder"] for r in old.get("runs", [])}
        except (ValueError, KeyError, TypeError, AttributeError):
            folders = {}
    if data_folders is not None:
        folders = dict(data_folders)
    taken = {f.lower() for f in folders.values()}
    files: list[str] = []
    runs = []
    finish_figures = None
    for name in ("figures", MANIFEST, REPORT):
        refuse_links(out / name, "out_dir")
    if figures:  # drawn in the background while the data are written
        finish_figures = start_figures(out / "figures", results, title=title)
        started.append(finish_figures)
    for label, res in results.items():
        folder = folders.get(label) or _slug(label, taken)
        runs.append({"label": label, "folder": folder})
        if data:
            refuse_links(out / folder, "out_dir", root=out)  # a planted link: refused
            dataclasses.replace(res, meta={**res.meta, "label": label}).save(out / folder)
            if csv:
                res.to_csv(out / folder / "timeseries.csv")
        for f in ("timeseries.parquet", "timeseries.csv"):
            if (out / folder / f).is_file():
                files.append(f"{folder}/{f}")
    if finish_figures is not None:
        files.extend(f"figures/{p.name}" for p in finish_figures())
    if figures and extra_figures:
        files.extend(_study_figures(out / "figures", extra_figures))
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
    shown = notes
    if incomplete:  # said on the page only: report.json keeps the notes as given
        shown = f"**Incomplete results**: {incomplete}. Only the runs found are reported.\n\n"
        shown += notes
    page = render_html(results, title=title, tables=tbls, scenario=doc, notes=shown, files=files)
    path = atomic_write_text(out / REPORT, page)
    for p in (path, manifest_path):  # temp files are created private; a report is to share
        os.chmod(p, 0o644)
    return path, runs


@dataclasses.dataclass
class StoredRun:
    """What :func:`load_run` reads back from a report folder. ``incomplete``: why the
    folder is not complete (empty when it is); ``skipped``: the run folders left out
    because they were not completely written (only with ``allow_incomplete``)."""

    title: str
    notes: str
    tables: list[dict[str, Any]] | None
    scenario: dict[str, Any] | None
    results: dict[str, Result]
    incomplete: str = ""
    skipped: list[str] = dataclasses.field(default_factory=list)


def _check_still_complete(d: Path) -> None:
    """A folder marked complete must still hold every run it listed then (its
    ``result.json`` and ``timeseries.parquet``): one that lost a file since is refused
    as damaged, naming the file, rather than reported (and marked complete) again."""
    st = folder_status(d)
    if not st or not st["complete"]:
        return
    runs = st.get("runs") or []
    if not isinstance(runs, list):
        raise ValidationError(str(d / STATUS), "damaged: 'runs' must be a list")
    for folder in runs:
        for name in ("result.json", "timeseries.parquet"):
            f = d / str(folder) / name
            if not f.is_file():
                raise ValidationError(
                    str(d),
                    f"damaged: {f} is missing, though the folder was marked complete "
                    f"({st.get('updated', '?')}); rerun it into a new folder",
                )
    if runs and not (d / MANIFEST).is_file():
        raise ValidationError(
            str(d), f"damaged: {d / MANIFEST} is missing, though the folder was marked complete"
        )


def load_run(result_dir: str | os.PathLike[str], *, allow_incomplete: bool = False) -> StoredRun:
    """Read a folder written by :func:`build_report` (or any folder whose subfolders hold
    saved results: each becomes a run labelled by its folder name).

    A folder whose ``status.json`` says it is not complete raises
    :class:`~armbench.util.errors.IncompleteResultError` unless ``allow_incomplete``: then the
    runs that were completely written are read and the others listed in ``skipped``. A
    damaged ``report.json`` or run is a ValidationError naming the file.
    """
    d = Path(result_dir)
    if not d.is_dir():
        raise ValidationError("result_dir", f"no such folder: {d}")
    why = incomplete_reason(d)
    if why is not None and not allow_incomplete:
        raise IncompleteResultError(
            str(d),
            f"incomplete results: {why}; rerun it, or report the runs it holds with "
            "--allow-incomplete",
        )
    _check_still_complete(d)
    manifest: dict[str, Any] = {}
    mp = d / MANIFEST
    if mp.is_file():
        manifest = _read_object(mp)
    results: dict[str, Result] = {}
    skipped: list[str] = []

    def read(folder: Path, label: str | None, listed: bool) -> None:
        if why is not None and not (folder / "result.json").is_file():
            skipped.append(folder.name)  # not completely written: the folder said so
            return
        if listed and not (folder / "timeseries.parquet").is_file():
            raise ValidationError(
                str(mp), f"lists the run {label!r} in {folder}, which holds no saved result"
            )
        res = load_result(folder)
        results[label if label is not None else str(res.meta.get("label") or folder.name)] = res

    runs = manifest.get("runs")
    if runs:
        if not isinstance(runs, list):
            raise ValidationError(str(mp), f"runs must be a list, got {type(runs).__name__}")
        for i, r in enumerate(runs):
            ok = isinstance(r, dict) and all(isinstance(r.get(k), str) for k in ("label", "folder"))
            if not ok:
                raise ValidationError(
                    str(mp), f"damaged: runs[{i}] must have a label and a folder, got {r!r}"
                )
            read(d / r["folder"], r["label"], True)
    else:
        for sub in sorted(p for p in d.iterdir() if p.is_dir()):
            if (sub / "timeseries.parquet").is_file():
                read(sub, None, False)
        if (d / "timeseries.parquet").is_file():
            read(d, d.name, False)
    if not results:
        raise ValidationError("result_dir", f"{d} holds no saved results (no */timeseries.parquet)")
    tables = manifest.get("tables")
    if tables is not None and not isinstance(tables, list):
        raise ValidationError(str(mp), f"tables must be a list, got {type(tables).__name__}")
    scenario = manifest.get("scenario")
    return StoredRun(
        title=str(manifest.get("title") or d.name),
        notes=str(manifest.get("notes") or ""),
        tables=tables,
        scenario=scenario if isinstance(scenario, dict) else None,
        results=results,
        incomplete=why or "",
        skipped=skipped,
    )


def rebuild(
    result_dir: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    figures: bool = True,
    copy_data: bool = False,
    allow_incomplete: bool = False,
) -> Path:
    """Rebuild the report of a stored result folder (into ``out_dir``, default the folder
    itself). The data are never rewritten in place; into another folder the report links
    to the runs' data where they are (relative links), unless ``copy_data``.

    An incomplete folder is refused (:func:`load_run`) unless ``allow_incomplete``: then
    the report of the runs it holds says so at the top, and the folder stays (and a new
    one is) marked incomplete."""
    run = load_run(result_dir, allow_incomplete=allow_incomplete)
    if copy_data:  # copy only what lies inside the folder, whatever its report.json says
        root = Path(result_dir).resolve()
        for label, folder in _run_folders(Path(result_dir), run).items():
            where = (Path(result_dir) / folder).resolve()
            if where != root and root not in where.parents:
                raise ValidationError(
                    str(Path(result_dir) / MANIFEST),
                    f"the run {label!r} is in {folder!r}, outside {result_dir}: --copy-data "
                    "copies only what lies inside the folder",
                )
    target = Path(result_dir) if out_dir is None else check_out_dir(out_dir)
    in_place = target.resolve() == Path(result_dir).resolve()
    links = None
    if not in_place and not copy_data:
        target.mkdir(parents=True, exist_ok=True)
        links = {
            label: os.path.relpath(Path(result_dir).resolve() / folder, target.resolve())
            for label, folder in _run_folders(Path(result_dir), run).items()
        }
    return build_report(
        target,
        run.results,
        title=run.title,
        tables=run.tables,
        scenario=run.scenario,
        notes=run.notes,
        data=not in_place and copy_data,
        figures=figures,
        data_folders=links,
        incomplete=_incomplete_text(run),
    )


def _incomplete_text(run: StoredRun) -> str:
    if not run.incomplete:
        return ""
    left = f" (left out, not completely written: {', '.join(run.skipped)})" if run.skipped else ""
    return run.incomplete + left


def _run_folders(d: Path, run: StoredRun) -> dict[str, str]:
    """label -> the run's folder inside ``d`` (as :func:`load_run` found it)."""
    mp = d / MANIFEST
    if mp.is_file():
        try:
            return {
                str(r["label"]): str(r["folder"])
                for r in json.loads(mp.read_text(encoding="utf-8")).get("runs", [])
            }
        except (ValueError, KeyError, TypeError):
            pass
    out = {}
    for sub in sorted(p for p in d.iterdir() if p.is_dir()):
        if (sub / "timeseries.parquet").is_file() and (sub / "result.json").is_file():
            label = str(load_result(sub).meta.get("label") or sub.name)
            out[label] = sub.name
    if (d / "timeseries.parquet").is_file():
        out[d.name] = "."
    return {k: v for k, v in out.items() if k in run.results}


def _study_figures(folder: Path, figs: Mapping[str, Any]) -> list[str]:
    """Write a study's own figures (matplotlib Figures or image paths) as PNG files."""
    folder.mkdir(parents=True, exist_ok=True)
    written, taken = [], set()
    for name, fig in figs.items():
        target = folder / f"study-{_slug(str(name), taken)}.png"
        if hasattr(fig, "savefig"):
            tmp = target.with_suffix(".tmp.png")
            fig.savefig(tmp, dpi=110)
            os.replace(tmp, target)
        elif isinstance(fig, str | os.PathLike) and Path(fig).is_file():
            shutil.copyfile(fig, target)
        else:
            continue
        written.append(f"figures/{target.name}")
    return written


def write_study(
    out_dir: str | os.PathLike[str], study: Any, *, figures: bool = True, csv: bool = False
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
    extra = getattr(study, "extra", None)
    skip = tuple(extra.get("own_metrics", ())) if isinstance(extra, dict) else ()
    tables = [*own, *metrics_tables(results, skip=skip)]
    return build_report(
        out_dir,
        results,
        title=str(getattr(study, "title", None) or study.name),
        tables=tables,
        scenario=getattr(study, "scenario", None),
        notes=_notes_text(getattr(study, "notes", "")),
        figures=figures,
        csv=csv,
        extra_figures=getattr(study, "figures", None) or None,
    )


def _notes_text(notes: Any) -> str:
    if notes is None:
        return ""
    if isinstance(notes, Mapping):
        return "\n".join(f"- {k}: {short_text(jsonable(v))}" for k, v in notes.items())
    return str(notes)
