"""Plugins: modules of an upper layer that fill a lower layer's registry when imported.

A lower layer never imports an upper one by name. The studies, for one, register their
own reference kinds (:func:`armbench.io.references.register_reference`) when
``armbench.studies`` is imported; the package's composition root (``armbench/__init__``)
lists that module here with :func:`add`, and a registry whose lookup misses a name calls
:func:`load` and looks again. So loading a scenario file that uses only built-in names
imports no study, and one that names a study's reference finds it.
"""

from __future__ import annotations

import importlib

__all__ = ["add", "load", "pending"]

_pending: list[str] = []


def add(module: str) -> None:
    """Import ``module`` (a dotted name) at the next :func:`load`."""
    if module not in _pending:
        _pending.append(module)


def pending() -> tuple[str, ...]:
    """The modules not imported yet."""
    return tuple(_pending)


def load() -> None:
    """Import every pending plugin module (once each)."""
    while _pending:
        importlib.import_module(_pending.pop(0))
