"""Scenario files (compatibility module): the loader is :mod:`armbench.io.scenarios`.

The seams: :mod:`armbench.io.schema` (checking plain data against fields),
:mod:`armbench.io.toml` (reading and writing documents), :mod:`armbench.io.references`
(the reference kinds) and :mod:`armbench.io.scenarios` (a document to Scenarios). This
module keeps the old names importable.
"""

from __future__ import annotations

from .io.scenarios import (
    ScenarioSet,
    event_kinds,
    load_document,
    load_file,
    load_scenarios,
    read_document,
    resolve,
    simulate_all,
    write_resolved,
)
from .io.toml import dumps as dumps_toml

__all__ = [
    "ScenarioSet",
    "dumps_toml",
    "event_kinds",
    "load_document",
    "load_file",
    "load_scenarios",
    "read_document",
    "resolve",
    "simulate_all",
    "write_resolved",
]
