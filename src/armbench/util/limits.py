"""Sizes refused before work starts: a batch's runs, control steps, result bytes and
worker processes, each against a limit an environment variable raises.

A batch is sized from its spec alone (sample counts, the lengths of the sweep axes and
their product, trials x training samples): nothing is materialised, no worker is forked,
before a size passes. Above a limit the batch is refused in one line naming the option,
the figure computed and the variable that raises the limit:

* ``ARMBENCH_MAX_RUNS`` (1000000): runs, a plant sample or sweep point x a controller;
* ``ARMBENCH_MAX_STEPS`` (10000000000): control steps, runs x duration / Ts;
* ``ARMBENCH_MAX_WORKERS`` (4 per core): local worker processes (``--workers``);
* ``ARMBENCH_MAX_RESULT_BYTES`` (2G): rows x bytes a row of ``runs.parquet`` and
  ``traces.parquet`` (:data:`armbench.batch.run.RESULT_BYTES`, a size read as
  ``ARMBENCH_MAX_MEMORY`` is).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass

from armbench.util.errors import ValidationError

__all__ = [
    "RUNS",
    "STEPS",
    "WORKERS",
    "Limit",
    "LimitError",
    "check_workers",
    "cores",
]


class LimitError(ValidationError):
    """A size over its limit. ``detail`` is the message without the field, so that a
    command line can name its own option (``--samples``) for the library's ``samples``."""

    def __init__(self, field: str, detail: str):
        self.detail = detail
        super().__init__(field, detail)


def cores() -> int:
    return os.cpu_count() or 1


@dataclass(frozen=True)
class Limit:
    """``env`` (a positive integer, ``5e6`` accepted, or what ``parse(text, env)`` reads)
    or else ``default`` (times the core count where ``per_core``) bounds a figure counted
    in ``unit``; ``show`` writes a figure beside its count (a size: ``1.9 GiB``)."""

    env: str
    default: int
    unit: str
    per_core: bool = False
    parse: Callable[[str, str], int] | None = None
    show: Callable[[int], str] | None = None
    example: str = "N"

    def value(self) -> int:
        text = os.environ.get(self.env, "").strip()
        if not text:
            return self.default * cores() if self.per_core else self.default
        if self.parse is not None:
            return self.parse(text, self.env)
        try:
            x = float(text)
        except ValueError:
            x = math.nan
        if not (math.isfinite(x) and x >= 1 and x == int(x)):
            raise ValidationError(
                self.env, f"must be a positive integer (e.g. 5000000 or 5e6), got {text!r}"
            )
        return int(x)

    def check(self, field: str, figure: int, how: str) -> None:
        """Refuse ``figure`` (``how``: the arithmetic that gave it, if any) above the
        limit."""
        limit = self.value()
        if figure > limit:
            what = f"{figure} {self.unit}" + (f" ({self.show(figure)})" if self.show else "")
            default = (
                f"{self.default} per core on {cores()} cores"
                if self.per_core
                else f"default {self._text(self.default)}"
            )
            raise LimitError(
                field,
                f"{how + ' = ' if how else ''}{what}, over the limit of {self._text(limit)} "
                f"({default}; set {self.env}={self.example} to raise it)",
            )

    def _text(self, x: int) -> str:
        return self.show(x) if self.show else str(x)


RUNS = Limit("ARMBENCH_MAX_RUNS", 1_000_000, "runs")
STEPS = Limit("ARMBENCH_MAX_STEPS", 10_000_000_000, "control steps")
WORKERS = Limit("ARMBENCH_MAX_WORKERS", 4, "worker processes", per_core=True)


def check_workers(workers: int | None, field: str = "workers") -> int:
    """The local worker count (None: one per core), refused below 0 or above
    :data:`WORKERS`: each is a forked process holding a copy of the parent."""
    k = cores() if workers is None else int(workers)
    if k < 0:
        raise ValidationError(field, f"must be >= 0, got {workers}")
    WORKERS.check(field, k, "")
    return k
