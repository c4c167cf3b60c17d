"""Reproducible studies: named comparisons of controllers on one arm and one test.

``names()`` lists them, ``run(name, **options)`` runs one and returns a
:class:`StudyResult` (per-controller :class:`~armbench.sim.result.Result` objects, a metrics
table, figures on request). Each study is one module of this package with a
``run(**options) -> StudyResult`` function; its docstring says what it reproduces.

Importing this package registers the studies' own reference kinds for scenario files
(``study:scorbot``, ``study:planar-2link``: :mod:`armbench.io.references`); the scenario
loader finds them through :mod:`armbench.util.plugins` and imports no study by name.
"""

from __future__ import annotations

import importlib
from typing import Any

from armbench.io.references import register_reference
from armbench.motion.trajectory import thesis_2link_reference
from armbench.studies import scorbot_path  # noqa: F401  (registers the reference kind "study:scorbot")
from armbench.studies.base import StudyResult, error_metrics, metrics_table
from armbench.util.errors import ValidationError

__all__ = [
    "StudyResult",
    "names",
    "describe",
    "summary",
    "run",
    "error_metrics",
    "metrics_table",
]

# name -> module in this package (each has run(**options) -> StudyResult)
_REGISTRY = {
    "scorbot": "scorbot",
    "planar-2link": "planar2link",
    "textbook": "textbook",
    "stanford": "stanford",
    "force": "force",
}

register_reference(
    "study:planar-2link",
    thesis_2link_reference,
    summary="the 2-link thesis reference: theta1 = sin t, theta2 = cos t",
)


def names() -> list[str]:
    """Names of the registered studies."""
    return list(_REGISTRY)


def describe(name: str) -> str:
    """What study ``name`` reproduces: its module's docstring."""
    if name not in _REGISTRY:
        raise ValidationError("study", f"unknown study {name!r}; known: {', '.join(_REGISTRY)}")
    return importlib.import_module(f"{__name__}.{_REGISTRY[name]}").__doc__ or ""


def summary(name: str) -> str:
    """One plain line on what study ``name`` reproduces: the first sentence of its module
    docstring, without markup (:func:`armbench.util.text.summary`)."""
    from armbench.util.text import summary as one_line

    return one_line(describe(name))


def run(name: str, **options: Any) -> StudyResult:
    """Run study ``name`` (see :func:`names`) with its options."""
    if name not in _REGISTRY:
        raise ValidationError("study", f"unknown study {name!r}; known: {', '.join(_REGISTRY)}")
    mod = importlib.import_module(f"{__name__}.{_REGISTRY[name]}")
    return mod.run(**options)
