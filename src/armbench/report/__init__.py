"""Reports: one self-contained HTML file per set of runs, with the data and PNG figures
beside it.

The package is split along its seams:

* :mod:`~armbench.report.tables`: the standard metrics tables, the table format and its
  check, number formatting, the best-cell rule;
* :mod:`~armbench.report.html`: the page (style sheet and renderer are package data files
  in ``assets/``);
* :mod:`~armbench.report.figures`: PNG figures with matplotlib;
* :mod:`~armbench.report.store`: report folders (the runs' data, ``report.json``), reading
  them back and rebuilding.

Every part reads a run through its :class:`~armbench.sim.result.RunSummary` only, so a live
result and the same result loaded from disk report identically. Reports hold no
wall-clock time of the runs; a caller who measured some (:mod:`armbench.sim.timing`) passes
:func:`armbench.sim.timing.timing_table` as one of the tables, labelled with the machine.
"""

from __future__ import annotations

from armbench.report.figures import decimate, write_figures
from armbench.report.html import MAX_POINTS, notes_html, render_html, versions
from armbench.report.store import (
    MANIFEST,
    REPORT,
    StoredRun,
    build_report,
    load_run,
    rebuild,
    write_study,
)
from armbench.report.tables import as_number, best_cells, check_table, format_cell, metrics_tables

__all__ = [
    "MANIFEST",
    "MAX_POINTS",
    "REPORT",
    "StoredRun",
    "as_number",
    "best_cells",
    "build_report",
    "check_table",
    "decimate",
    "format_cell",
    "load_run",
    "metrics_tables",
    "notes_html",
    "rebuild",
    "render_html",
    "versions",
    "write_figures",
    "write_study",
]
