"""Reproducible studies: named comparisons of controllers on one arm and one test.

``names()`` lists them, ``run(name, **options)`` runs one and returns a
:class:`StudyResult` (per-controller :class:`~armbench.result.Result` objects, a metrics
table, figures on request). Each study is one module of this package with a
``run(**options) -> StudyResult`` function; its docstring says what it reproduces.
"""

from __future__ import annotations

import importlib
from typing import Any

from ..errors import ValidationError
from .base import StudyResult, error_metrics, metrics_table

__all__ = ["StudyResult", "names", "run", "error_metrics", "metrics_table"]

# name -> module in this package (each has run(**options) -> StudyResult)
_REGISTRY = {"scorbot": "scorbot", "planar-2link": "planar2link"}


def names() -> list[str]:
    """Names of the registered studies."""
    return list(_REGISTRY)


def run(name: str, **options: Any) -> StudyResult:
    """Run study ``name`` (see :func:`names`) with its options."""
    if name not in _REGISTRY:
        raise ValidationError("study", f"unknown study {name!r}; known: {', '.join(_REGISTRY)}")
    mod = importlib.import_module(f"{__name__}.{_REGISTRY[name]}")
    return mod.run(**options)
