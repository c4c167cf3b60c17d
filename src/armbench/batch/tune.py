"""Fair tuning: Optuna's seeded TPE on training plant samples, scored on held-out ones.

:func:`tune` searches one controller's gains: each trial runs the controller on the same
``train`` plant samples (stream 0 of the uncertainty: samples 0..train-1) and scores the
``objective``; the best gains (and, beside them, the file's own gains) are then run on
``heldout`` other plant samples (stream 1), which no trial saw. :func:`compare` tunes
every controller of a scenario with the same trial budget, the same objective, the same
training samples and the same sampler seed, then compares them on the same held-out
samples, paired (:func:`armbench.analysis.stats.paired`).

Search space: a mapping from key paths to ranges, ``"loguniform(a, b)"``,
``"uniform(a, b)"``, ``"int(a, b)"`` or ``"choice(a, b, ...)"``. A path is either relative
to the controller's table (``gains.Kp[0]``, ``inner.gains.Kp[1]`` for a wrapper such as
``voltage-drive``) or absolute (``controllers[3].gains.Kp[0]``). The default space takes
every positive gain of the controller whose name starts with ``K`` or ends in ``_gain``
(one entry per joint for a vector), log-uniform in [x / factor, x * factor] around the
file's value x (``factor = 5``).

Objective: ``METRIC`` (e.g. ``rms``: the mean over joints), ``METRIC:max`` or
``METRIC:sum`` over joints, or ``METRIC[j]`` one joint; then the mean over the training
samples. A sample that diverges or fails scores ``penalty`` (1e6), so the sampler learns
to avoid the region. Lower is better.

Resumable: each finished trial is one line of ``trials.jsonl``; started again, a tuning
replays the stored trials through the same seeded sampler (checking that it proposes the
same gains) and goes on, so the trial sequence equals an uninterrupted one.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from armbench.batch.run import (
    BatchResult,
    Executor,
    Plan,
    _controller_indices,
    _out,
    bind,
    check_count,
    check_size,
    executor,
    run_batch,
    sample_jobs,
    value_kinds,
    warm,
)
from armbench.batch.store import BatchStore, scenario_hash
from armbench.batch.uncertainty import Uncertainty, nominal_value, parse_path
from armbench.util.errors import ValidationError
from armbench.util.json import plain
from armbench.util.lock import folder_lock

__all__ = ["CompareResult", "TuneResult", "compare", "default_space", "objective_value", "tune"]

PENALTY = 1e6
_RANGE = re.compile(r"^\s*(loguniform|uniform|int|choice)\s*\((.*)\)\s*$")


@dataclass(frozen=True)
class Dim:
    """One dimension of a search space: the key path (absolute), its name in the
    trials (relative to the controller) and its range."""

    path: str
    name: str
    kind: str
    args: tuple[Any, ...]

    def suggest(self, trial: Any) -> Any:
        if self.kind == "loguniform":
            return trial.suggest_float(self.name, self.args[0], self.args[1], log=True)
        if self.kind == "uniform":
            return trial.suggest_float(self.name, self.args[0], self.args[1])
        if self.kind == "int":
            return trial.suggest_int(self.name, int(self.args[0]), int(self.args[1]))
        return trial.suggest_categorical(self.name, list(self.args))

    def text(self) -> str:
        return f"{self.kind}({', '.join(repr(a) for a in self.args)})"


def _parse_range(spec: Any, where: str) -> tuple[str, tuple[Any, ...]]:
    if isinstance(spec, Mapping) and len(spec) == 1:
        ((kind, args),) = spec.items()
        args = tuple(args) if isinstance(args, list | tuple) else (args,)
    elif isinstance(spec, str) and _RANGE.match(spec):
        kind, body = _RANGE.match(spec).groups()  # type: ignore[union-attr]
        try:
            args = tuple(float(a) for a in body.split(",") if a.strip())
        except ValueError:
            raise ValidationError(where, f"not a range: {spec!r}") from None
    else:
        raise ValidationError(
            where,
            f"not a range: {spec!r}; write 'loguniform(a, b)', 'uniform(a, b)', 'int(a, b)' "
            "or 'choice(a, b, ...)'",
        )
    if kind not in ("loguniform", "uniform", "int", "choice"):
        raise ValidationError(where, f"unknown range kind {kind!r}")
    if kind != "choice":
        if len(args) != 2 or not args[0] < args[1]:
            raise ValidationError(where, f"{kind} needs low < high, got {args}")
        if kind == "loguniform" and not args[0] > 0:
            raise ValidationError(where, f"loguniform needs low > 0, got {args[0]}")
    elif not args:
        raise ValidationError(where, "choice needs at least one value")
    return kind, args


def _gain_keys(tbl: Mapping[str, Any], prefix: str) -> Iterable[tuple[str, Any]]:
    gains = tbl.get("gains", {})
    for k, v in gains.items():
        if not (k.startswith("K") or k.endswith("_gain")):
            continue
        yield f"{prefix}gains.{k}", v
    for k, v in tbl.items():
        if isinstance(v, dict) and "name" in v and "gains" in v:  # a nested controller
            yield from _gain_keys(v, f"{prefix}{k}.")


def default_space(doc: Mapping[str, Any], controller: int, factor: float = 5.0) -> dict[str, str]:
    """Every positive ``K*`` / ``*_gain`` gain of controller ``controller``:
    ``loguniform(x / factor, x * factor)`` per entry."""
    out: dict[str, str] = {}
    for rel, v in _gain_keys(doc["controllers"][controller], ""):
        items = (
            [(rel, v)] if not isinstance(v, list) else [(f"{rel}[{j}]", x) for j, x in enumerate(v)]
        )
        for name, x in items:
            if isinstance(x, int | float) and not isinstance(x, bool) and x > 0:
                out[name] = f"loguniform({x / factor!r}, {x * factor!r})"
    if not out:
        label = doc["controllers"][controller]["label"]
        raise ValidationError(
            "space", f"controller {label!r} has no positive K*/ *_gain gain: give the space"
        )
    return out


def _dims(doc: Mapping[str, Any], k: int, space: Mapping[str, Any], n: int) -> list[Dim]:
    dims = []
    for name, spec in space.items():
        tok = parse_path(name)
        if tok[0] == "controllers":
            if tok[1] != k:
                raise ValidationError(
                    name, f"belongs to controllers[{tok[1]}], not controllers[{k}]"
                )
            path = name
            rel = name.split(".", 1)[1] if "." in name else name
        else:
            path, rel = f"controllers[{k}].{name}", name
        nominal_value(dict(doc), path, n, allow_array=False)
        kind, args = _parse_range(spec, path)
        dims.append(Dim(path, rel, kind, args))
    return dims


def objective_value(
    rows: Sequence[Mapping[str, Any]], objective: str, n: int, penalty: float = PENALTY
) -> tuple[float, int]:
    """(mean over the rows of the objective, number of failed rows)."""
    m = re.fullmatch(r"\s*([A-Za-z_]+)\s*(?::\s*(mean|max|sum)|\[(\d+)\])?\s*", objective)
    if m is None:
        raise ValidationError(
            "objective", f"write METRIC, METRIC:max, METRIC:sum or METRIC[j], got {objective!r}"
        )
    metric, agg, joint = m.groups()
    from armbench.batch.run import METRICS

    if metric not in METRICS:
        raise ValidationError(
            "objective", f"unknown metric {metric!r}; known: {', '.join(METRICS)}"
        )
    if joint is not None and int(joint) >= n:
        raise ValidationError("objective", f"joint {joint} out of range (n = {n})")
    scores, failed = [], 0
    for r in rows:
        vals = np.array([r[f"{metric}_{j}"] for j in range(n)], float)
        if r["status"] != "ok":
            failed += 1
            scores.append(penalty)
            continue
        if joint is not None:
            s = vals[int(joint)]
        elif agg == "max":
            s = np.max(vals)
        elif agg == "sum":
            s = np.sum(vals)
        else:
            s = np.mean(vals)
        scores.append(float(s) if math.isfinite(s) else penalty)
    return float(np.mean(scores)) if scores else penalty, failed


@dataclass
class TuneResult:
    """A finished tuning: the trials, the best gains and their held-out runs."""

    label: str
    best_params: dict[str, Any]
    best_value: float
    trials: list[dict[str, Any]]
    heldout: BatchResult | None
    path: Path
    space: dict[str, str] = field(default_factory=dict)

    def history(self) -> list[tuple[int, float, float]]:
        """(trial, value, best so far) per trial: the tuning history."""
        best, out = math.inf, []
        for t in self.trials:
            best = min(best, t["value"])
            out.append((t["trial"], t["value"], best))
        return out


def _read_trials(path: Path) -> list[dict[str, Any]]:
    from armbench.batch.store import read_trials

    return read_trials(path)


def _append(path: Path, rec: Mapping[str, Any]) -> None:
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(plain(rec)) + "\n")
        f.flush()
        os.fsync(f.fileno())


def tune(
    scenario: Any,
    controller: str | int,
    *,
    space: Mapping[str, Any] | None = None,
    trials: int = 50,
    objective: str = "rms",
    uncertainty: Uncertainty | Mapping[str, Any] | None = None,
    train: int = 8,
    heldout: int = 30,
    seed: int = 0,
    out: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    dask: str | None = None,
    progress: Callable[[dict[str, Any]], Any] | None = None,
    factor: float = 5.0,
    penalty: float = PENALTY,
    ex: Executor | None = None,
) -> TuneResult:
    """Tune one controller (label or index) of ``scenario``; see the module docstring.

    Returns a :class:`TuneResult`: ``best_params`` (key path -> value), ``trials``
    (trial, params, value, failed), ``heldout`` (a BatchResult: point 0 the tuned gains,
    point 1 the file's gains, on ``heldout`` samples of stream 1).
    """
    import optuna

    _check_counts(trials, train, heldout)
    bound, base = bind(scenario, uncertainty)
    doc = bound.doc
    (k,) = _controller_indices(doc, [controller])
    _check_tuning_size(doc, bound.n, 1, trials, train, heldout, len(bound.params), workers, dask)
    label = doc["controllers"][k]["label"]
    space = dict(space) if space else default_space(doc, k, factor)
    dims = _dims(doc, k, space, bound.n)
    objective_value([], objective, bound.n)  # checks the objective's spelling
    target = _out(out, "tune")
    plan = Plan(doc, bound.n, base)
    manifest = {
        "kind": "tune",
        "seed": seed,
        "controller": label,
        "space": {d.path: d.text() for d in dims},
        "objective": objective,
        "uncertainty": {p.path: p.dist.text() for p in bound.params},
        "train": train,
        "heldout": heldout,
        "trials": trials,
        "penalty": penalty,
    }
    with folder_lock(target, "out"):  # one writer per folder
        store = BatchStore(target)
        store.open(
            {"scenario_hash": scenario_hash(doc), "scenario_name": doc.get("name", ""), **manifest},
            doc,
            None,
        )
        log = target / "trials.jsonl"
        stored = _read_trials(log)

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        sampler = optuna.samplers.TPESampler(seed=seed)
        study = optuna.create_study(direction="minimize", sampler=sampler)
        records: list[dict[str, Any]] = []
        for rec in stored[:trials]:  # replay: the sampler must propose the stored gains again
            t = study.ask()
            params = {d.name: d.suggest(t) for d in dims}
            if any(params[d.name] != rec["params"].get(d.name) for d in dims):
                raise ValidationError(
                    "out",
                    f"{target}: trial {rec['trial']} does not replay (another optuna version?)",
                )
            study.tell(t, rec["value"])
            records.append(rec)
        own = ex is None
        if len(records) < trials or heldout:
            if own and (dask == "local" or not dask and (workers is None or workers > 0)):
                warm(plan)
            ex = ex if ex is not None else executor(workers, dask)
        try:
            while len(records) < trials:
                t = study.ask()
                params = {d.name: d.suggest(t) for d in dims}
                fixed = {d.path: params[d.name] for d in dims}
                jobs = sample_jobs(
                    bound, [k], range(train), seed=seed, stream=0, point=t.number, fixed=fixed
                )
                rows = [row for row, _ in ex.imap(plan, jobs)]  # type: ignore[union-attr]
                rows.sort(key=lambda r: r["sample"])
                value, failed = objective_value(rows, objective, bound.n, penalty)
                study.tell(t, value)
                rec = {"trial": t.number, "params": params, "value": value, "failed": failed}
                if failed:  # why: a diverging gain set, or a scenario problem worth seeing
                    rec["message"] = next(r["message"] for r in rows if r["status"] != "ok")
                _append(log, rec)
                records.append(rec)
                if progress is not None:
                    progress(rec)
            best = min(records, key=lambda r: (r["value"], r["trial"]))
            best_params = {d.path: best["params"][d.name] for d in dims}
            result_heldout = None
            if heldout:
                jobs = sample_jobs(
                    bound, [k], range(heldout), seed=seed, stream=1, point=0, fixed=best_params
                )
                jobs += sample_jobs(bound, [k], range(heldout), seed=seed, stream=1, point=1)
                result_heldout = run_batch(
                    plan, jobs, target, manifest, value_kinds=value_kinds(bound), ex=ex
                )
        finally:
            if own and ex is not None:
                ex.close()
        store.write_table(
            "trials",
            [
                {"trial": r["trial"], "value": r["value"], "failed": r["failed"], **r["params"]}
                for r in records
            ],
        )
        return TuneResult(
            label, best_params, best["value"], records, result_heldout, target, dict(space)
        )


def _check_counts(trials: Any, train: Any, heldout: Any) -> None:
    check_count("trials", trials)
    check_count("train", train)
    check_count("heldout", heldout, least=0)


def _check_tuning_size(
    doc: Mapping[str, Any],
    n: int,
    controllers: int,
    trials: int,
    train: int,
    heldout: int,
    sampled: int,
    workers: int | None,
    dask: str | None,
) -> None:
    """Per controller: trials x train runs, then the tuned and the file's gains on the
    held-out samples (the rows stored). The field named is the largest factor."""
    field = max(
        ("trials", trials * train, trials),
        ("train", trials * train, train),
        ("heldout", 2 * heldout, heldout),
        key=lambda f: (f[1], f[2]),
    )[0]
    per = trials * train + 2 * heldout
    check_size(
        doc,
        n,
        field,
        controllers * per,
        f"{trials} trials x {train} training samples + 2 x {heldout} held-out samples"
        if controllers == 1
        else f"({trials} trials x {train} training samples + 2 x {heldout} held-out "
        f"samples) x {controllers} controllers",
        rows=controllers * 2 * heldout,
        value_bytes=8 * sampled,
        workers=workers,
        dask=dask,
    )


@dataclass
class CompareResult:
    """Every controller tuned with the same budget, compared on the same held-out plants.

    ``table``: the held-out rows of the tuned gains (point 0) of every controller;
    ``tuned``: label -> TuneResult; ``summary`` / ``paired``: the statistics."""

    tuned: dict[str, TuneResult]
    table: Any
    path: Path
    objective: str

    def summary(
        self, metrics: Sequence[str] = ("rms", "max_abs", "iae"), **kw: Any
    ) -> dict[str, Any]:
        from armbench.analysis.stats import summarize

        return summarize(self.table, metrics=metrics, **kw)

    def paired(self, metric: str | None = None, **kw: Any) -> list[dict[str, Any]]:
        from armbench.analysis.stats import paired

        m = metric or re.split(r"[:\[]", self.objective)[0]
        return paired(self.table, metric=m, **kw)


def compare(
    scenario: Any,
    *,
    controllers: Iterable[str | int] | None = None,
    spaces: Mapping[str, Mapping[str, Any]] | None = None,
    trials: int = 50,
    objective: str = "rms",
    uncertainty: Uncertainty | Mapping[str, Any] | None = None,
    train: int = 8,
    heldout: int = 30,
    seed: int = 0,
    out: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    dask: str | None = None,
    progress: Callable[[str, dict[str, Any]], Any] | None = None,
    factor: float = 5.0,
) -> CompareResult:
    """Tune each controller (default: all) with the same ``trials``, ``objective``,
    training samples and seed (``spaces``: label -> space, default
    :func:`default_space`), then compare the tuned gains on the same ``heldout``
    samples. Each tuning is its own folder ``out/<n>-<label>``; ``out/comparison.parquet``
    holds the held-out table."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from armbench.util.atomic import atomic_write

    _check_counts(trials, train, heldout)
    bound, base = bind(scenario, uncertainty)  # the uncertainty refused before any tuning
    doc = bound.doc
    idx = _controller_indices(doc, controllers)
    _check_tuning_size(
        doc, bound.n, len(idx), trials, train, heldout, len(bound.params), workers, dask
    )
    target = _out(out, "compare")
    target.mkdir(parents=True, exist_ok=True)
    spaces = dict(spaces or {})
    labels = [doc["controllers"][k]["label"] for k in idx]
    unknown = set(spaces) - set(labels)
    if unknown:
        raise ValidationError(
            "spaces", f"unknown controller(s) {sorted(unknown)}; labels: {labels}"
        )
    tuned: dict[str, TuneResult] = {}
    if dask == "local" or not dask and (workers is None or workers > 0):
        warm(Plan(doc, 0, base))  # before the fork (n: no values to set here)
    own_ex = executor(workers, dask)
    try:
        for k, lb in zip(idx, labels, strict=True):
            slug = re.sub(r"[^A-Za-z0-9]+", "-", lb).strip("-").lower()

            def cb(rec: dict[str, Any], lb: str = lb) -> None:
                if progress is not None:
                    progress(lb, rec)

            tuned[lb] = tune(
                scenario,
                k,
                space=spaces.get(lb),
                trials=trials,
                objective=objective,
                uncertainty=uncertainty,
                train=train,
                heldout=heldout,
                seed=seed,
                out=target / f"{k}-{slug}",
                progress=cb,
                factor=factor,
                ex=own_ex,
            )
    finally:
        if own_ex is not None:
            own_ex.close()
    parts = []
    for r in tuned.values():
        if r.heldout is None:
            continue
        t = r.heldout.table
        mask = pc.equal(t.column("point"), 0)
        t = t.filter(mask)
        keep = [c for c in t.column_names if not c.startswith("controllers[")]
        parts.append(t.select(keep))
    table = pa.concat_tables(parts, promote_options="permissive") if parts else None
    if table is not None:
        atomic_write(target / "comparison.parquet", lambda tmp: pq.write_table(table, tmp))
    return CompareResult(tuned, table, target, objective)
