"""What a study returns: labelled results, tables in a generic layout, and notes; and how
a study's options given as text (``armbench study NAME -O KEY=VALUE``) are read by the
types its ``run`` declares."""

from __future__ import annotations

import collections.abc as cabc
import inspect
import multiprocessing as mp
import tomllib
import types
import typing
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from armbench.sim.result import Result
from armbench.util.errors import ValidationError
from armbench.util.procs import bind_to_parent
from armbench.util.schema import coerce, describe, finite, toml_type, type_hints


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


# --------------------------------------------------------------------------- options as text

_PLURAL = {str: "strings", float: "numbers", int: "integers", bool: "true/false values"}
_EXAMPLE = {bool: "true", int: "3", float: "2.0", str: '"name"'}


def _members(h: Any) -> tuple[Any, ...]:
    """The types a hint admits, None left out (TOML cannot give it)."""
    if typing.get_origin(h) in (typing.Union, types.UnionType):
        return tuple(a for a in typing.get_args(h) if a is not type(None))
    return (h,)


def _as_tuple(h: Any) -> Any:
    """``Sequence[X]`` and ``list[X]`` as ``tuple[X, ...]``, the form
    :func:`armbench.util.schema.coerce` checks entry by entry, so that a bare word is not
    read as a sequence of letters."""
    out = []
    for a in _members(h):
        origin = typing.get_origin(a)
        if origin in (list, cabc.Sequence, cabc.MutableSequence) or a in (list, cabc.Sequence):
            (entry,) = typing.get_args(a) or (Any,)
            a = tuple[entry, ...]
        out.append(a)
    return out[0] if len(out) == 1 else typing.Union[tuple(out)]  # noqa: UP007


def _what(h: Any) -> tuple[str, str]:
    """(what a value of ``h`` must be, an example of one in TOML)."""
    parts, examples = [], []
    for a in _members(h):
        args = typing.get_args(a)
        if typing.get_origin(a) is tuple and args:
            fixed = not (len(args) == 2 and args[1] is Ellipsis)
            count = f"{len(args)} " if fixed else ""
            parts.append(f"an array of {count}{_PLURAL.get(args[0], describe(args[0]))}")
            one = _EXAMPLE.get(args[0], "")
            examples.append(f"[{', '.join([one] * (len(args) if fixed else 1))}]" if one else "")
        else:
            parts.append(describe(a))
            examples.append(_EXAMPLE.get(a, ""))
    return " or ".join(dict.fromkeys(parts)), next((e for e in examples if e), "")


def option_value(text: str, hint: Any, field: str) -> Any:
    """One option given as text: read as TOML (``2.0``, ``true``, ``["PID", "Fuzzy"]``,
    ``"ideal"``) and checked against the type ``hint`` the study declares for it
    (:func:`armbench.util.schema.coerce`), so that a number given as text, a bare word for
    an array or an integer for a flag is refused naming ``field`` and the type, and a
    number must be finite. Where the type is a string the text itself is the value when
    it is no TOML (``plant=ideal``) or TOML of another type (``figure_dir=2024``)."""
    text = text.strip()
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text
    if hint is Any:
        return value
    h = _as_tuple(hint)
    try:
        out = coerce(value, h, field)
    except ValidationError as e:
        admits_text = any(a is str or typing.get_origin(a) is typing.Literal for a in _members(h))
        if admits_text and not isinstance(value, str):
            return coerce(text, h, field)
        what, example = _what(h)
        key = field.rsplit(" ", 1)[-1]
        eg = f"; e.g. {key}={example}" if example else ""
        raise ValidationError(
            field, f"must be {what}, got {value!r} ({toml_type(value)}){eg}"
        ) from e
    finite(value, field)
    return out


def option_types(run: Callable[..., Any]) -> tuple[dict[str, Any], bool]:
    """The keyword options a study's ``run`` declares (name -> type hint, ``Any`` where it
    gives none) and whether it takes others too (``**options``)."""
    params = inspect.signature(run).parameters
    hints = type_hints(run)
    named = {
        k: hints.get(k, Any)
        for k, p in params.items()
        if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
    }
    return named, any(p.kind is p.VAR_KEYWORD for p in params.values())


def parse_options(
    items: Sequence[str], run: Callable[..., Any] | None = None, study: str = ""
) -> dict[str, Any]:
    """``KEY=VALUE`` texts (the command line's ``-O``) as keyword options of ``run``: each
    value read by the type ``run`` declares for it (:func:`option_value`), a key it does
    not take refused with the list of those it does. Without ``run`` (a registry that
    declares nothing) a value is read as TOML, else taken as a plain string. Errors name
    ``--option KEY``."""
    named, more = option_types(run) if run is not None else ({}, True)
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise ValidationError("--option", f"must be KEY=VALUE with KEY a name, got {item!r}")
        where = f"--option {key}"
        if key not in named and not more:
            raise ValidationError(
                where, f"study {study!r} has no option {key!r}; its options: {', '.join(named)}"
            )
        out[key] = option_value(text, named.get(key, Any), where)
    return out
