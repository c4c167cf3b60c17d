"""What a study returns: labelled results, tables in a generic layout, and notes."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from armbench.sim.result import Result
from armbench.util.procs import bind_to_parent


@dataclass
class StudyResult:
    """name, title (default: the name); results: label -> Result; tables: list of dicts
    with "title", "columns", "rows" (lists), "best" (per column "min", "max" or None);
    notes: text, or a dict of study-specific figures (e.g. final parameter estimates);
    metrics: label -> {metric -> per-joint array} (:func:`error_metrics`); options: what
    the study ran with; figures: matplotlib Figures or paths; extra: anything else."""

    name: str
    results: dict[str, Result]
    title: str = ""
    tables: list[dict[str, Any]] = field(default_factory=list)
    notes: Any = ""
    metrics: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    options: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.title = self.title or self.name

    @property
    def controllers(self) -> list[str]:
        return list(self.results)

    def metrics_text(self, metrics: tuple[str, ...] = ("rms", "max_abs", "final")) -> str:
        """``metrics`` as a plain-text table, one row per controller and joint."""
        head = f"{'controller':<28}{'joint':>6}" + "".join(f"{m:>14}" for m in metrics)
        lines = [head, "-" * len(head)]
        for c, row in self.metrics.items():
            n = len(next(iter(row.values())))
            for j in range(n):
                vals = "".join(f"{float(row[m][j]):>14.4e}" for m in metrics)
                lines.append(f"{c:<28}{j:>6}{vals}")
        return "\n".join(lines)

    def figure(self) -> Any:
        """Position and velocity errors over time, per joint, every controller overlaid."""
        from matplotlib.figure import Figure

        n = next(iter(self.results.values())).n
        fig = Figure(figsize=(10, 2.6 * n))
        axes = fig.subplots(n, 2, squeeze=False, sharex=True)
        for label, res in self.results.items():
            for j in range(n):
                axes[j, 0].plot(res.t, res.e[:, j], label=label, lw=1)
                axes[j, 1].plot(res.t, res.ed[:, j], label=label, lw=1)
        for j in range(n):
            axes[j, 0].set_ylabel(f"e{j + 1} [rad]")
            axes[j, 1].set_ylabel(f"e{j + 1}' [rad/s]")
            for a in axes[j]:
                a.grid(True, alpha=0.3)
        axes[-1, 0].set_xlabel("t [s]")
        axes[-1, 1].set_xlabel("t [s]")
        axes[0, 0].legend(fontsize=7)
        fig.suptitle(self.title)
        fig.tight_layout()
        self.figures["errors"] = fig
        return fig

    def table(self, title_prefix: str) -> dict[str, Any]:
        for t in self.tables:
            if t["title"].startswith(title_prefix):
                return t
        raise KeyError(title_prefix)

    def to_text(self) -> str:
        """The tables as aligned plain text."""
        out = [self.title, ""]
        for t in self.tables:
            out.append(t["title"])
            cols = [str(c) for c in t["columns"]]
            rows = [[_fmt(v) for v in r] for r in t["rows"]]
            w = [
                max(len(c), *(len(r[i]) for r in rows)) if rows else len(c)
                for i, c in enumerate(cols)
            ]
            out.append("  ".join(c.ljust(w[i]) for i, c in enumerate(cols)))
            for r in rows:
                out.append("  ".join(v.ljust(w[i]) for i, v in enumerate(r)))
            out.append("")
        if self.notes:
            out.append(self.notes)
        return "\n".join(out)


def error_metrics(res: Result, *, early: float = 2.0, late: float = 2.0) -> dict[str, np.ndarray]:
    """Per-joint tracking figures of one run: ``rms`` and ``max_abs`` of the position
    error, ``final`` (|e| at the last sample), ``rms_ed``/``max_abs_ed`` of the velocity
    error, ``early_max`` (max |e| over the first ``early`` seconds) and ``late_max``
    (over the last ``late`` seconds)."""
    e, ed, t = res.e, res.ed, res.t
    first = t <= t[0] + early
    last = t >= t[-1] - late
    return {
        "rms": np.sqrt(np.mean(e**2, axis=0)),
        "max_abs": np.max(np.abs(e), axis=0),
        "final": np.abs(e[-1]),
        "rms_ed": np.sqrt(np.mean(ed**2, axis=0)),
        "max_abs_ed": np.max(np.abs(ed), axis=0),
        "early_max": np.max(np.abs(e[first]), axis=0),
        "late_max": np.max(np.abs(e[last]), axis=0),
    }


def metrics_table(
    title: str,
    metrics: dict[str, dict[str, np.ndarray]],
    keys: tuple[str, ...] = ("rms", "max_abs", "final"),
) -> dict[str, Any]:
    """A report table (the generic layout) of ``metrics``: one row per controller,
    one column per metric and joint, smaller is better."""
    labels = list(metrics)
    n = len(next(iter(metrics.values()))[keys[0]]) if labels else 0
    cols = ["Controller"] + [f"{k} q{j + 1}" for k in keys for j in range(n)]
    rows = [[c] + [float(metrics[c][k][j]) for k in keys for j in range(n)] for c in labels]
    return {
        "title": title,
        "columns": cols,
        "rows": rows,
        "best": [None] + ["min"] * (len(cols) - 1),
    }


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if v != v or v in (float("inf"), float("-inf")):
            return str(v)
        return f"{v:.4f}" if abs(v) < 1e4 else f"{v:.3g}"
    return str(v)


@contextmanager
def worker_pool(workers: int) -> Iterator[Any]:
    """A pool of ``workers`` forked processes for a study's runs, safe under Ctrl-C.

    A terminal's Ctrl-C signals the whole process group: plain pool workers would each
    print a KeyboardInterrupt traceback (and a later ``Pool.__del__`` an OSError). These
    workers ignore SIGINT and die with the parent whatever ends it
    (:func:`armbench.util.procs.bind_to_parent`); the parent, which alone receives the
    interrupt, ends them
    (``terminate``) on the way out of the ``with`` block, on an interrupt or any error, so
    the user sees one line and no process is left behind. On a normal exit the pool is
    closed and joined."""
    pool = mp.get_context("fork").Pool(workers, bind_to_parent)
    try:
        yield pool
    except BaseException:
        pool.terminate()
        pool.join()
        raise
    pool.close()
    pool.join()
