"""Reproducible studies: named comparisons of controllers on one arm and one test.

``names()`` lists them, ``run(name, **options)`` runs one and returns a
:class:`StudyResult` (per-controller :class:`~armbench.result.Result` objects, a metrics
table, figures on request). Each study is one module of this package with a
``run(**options) -> StudyResult`` function; its docstring says what it reproduces.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ValidationError
from ..result import Result

__all__ = ["StudyResult", "names", "run", "error_metrics"]

# name -> module in this package (each has run(**options); scorbot.py returns the
# table-layout StudyResult of studies/base.py)
_REGISTRY = {"scorbot": "scorbot", "planar-2link": "planar2link"}


@dataclass
class StudyResult:
    """The outcome of a study.

    name: the study; results: controller label -> Result; metrics: controller label ->
    {metric -> per-joint array} (see :func:`error_metrics`); options: the options the
    study ran with; notes: study-specific figures (e.g. final parameter estimates);
    figures: matplotlib Figures, filled when the study ran with ``figures=True`` (or by
    :meth:`figure`).
    """

    name: str
    results: dict[str, Result]
    metrics: dict[str, dict[str, np.ndarray]]
    options: dict[str, Any] = field(default_factory=dict)
    notes: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)

    @property
    def controllers(self) -> list[str]:
        return list(self.results)

    def table(self, metrics: tuple[str, ...] = ("rms", "max_abs", "final")) -> str:
        """The metrics as a plain-text table, one row per controller and joint."""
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
        fig.suptitle(self.name)
        fig.tight_layout()
        self.figures["errors"] = fig
        return fig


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


def names() -> list[str]:
    """Names of the registered studies."""
    return list(_REGISTRY)


def run(name: str, **options: Any) -> StudyResult:
    """Run study ``name`` (see :func:`names`) with its options."""
    if name not in _REGISTRY:
        raise ValidationError("study", f"unknown study {name!r}; known: {', '.join(_REGISTRY)}")
    mod = importlib.import_module(f"{__name__}.{_REGISTRY[name]}")
    return mod.run(**options)
