"""Running many simulations: jobs, a local process pool or a dask.distributed cluster.

A :class:`Plan` holds what every run shares (the resolved scenario document); a
:class:`Job` is one run: a plant sample (or sweep point) and one controller, with the
values it sets and its sensor-noise seed. :func:`execute` turns a job into a table row
(``Result.metrics()`` per joint; a :class:`~armbench.util.errors.DivergenceError` is the
status ``diverged``, any other failure ``error``, and the batch goes on) and the run's
tracking error on a coarse time grid. A metric cell is a number, ``inf`` (never: a
compensation time that never ended), ``NaN`` (not measurable) or null (the run failed, or
the metric does not apply to it); :mod:`armbench.analysis.stats` counts each kind.
:func:`run_batch` runs the jobs a batch directory does not hold yet on an executor and
stores the rows as they finish.

Executors (:func:`executor`): ``workers=0`` in this process; ``workers=K`` a local pool of
K processes (forked after the numba kernels are warmed here, so every worker starts with
them compiled; the default K is the number of cores, at most 4 per core unless
``ARMBENCH_MAX_WORKERS`` says otherwise); ``dask="tcp://host:8786"`` a running
``dask.distributed`` scheduler (its workers need armbench installed), ``dask="local"`` a
``LocalCluster`` of K single-threaded worker processes. A worker lost mid-batch only
delays its task: dask reruns it elsewhere, and the store keeps one row per run id.

Sizes: :func:`check_size` refuses a batch whose runs, control steps or result bytes pass
their limits (:mod:`armbench.util.limits`), computed from the spec before any job is
built or worker forked.

Plugins: a worker started afresh (spawned, or dask's) has imported nothing of its
parent's. Every task is plain data, and :func:`execute` imports the Plan's ``plugins``
(the ``--plugin`` modules) and the document's own top-level ``plugins`` before anything
else (a worker that cannot is an error that stops the batch, naming the module); an
installed package's entry points need neither. A remote dask worker needs the plugin
packages installed, as it needs armbench.
"""

from __future__ import annotations

import copy
import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from armbench.batch.store import BatchStore, scenario_hash
from armbench.batch.uncertainty import (
    BoundUncertainty,
    Uncertainty,
    apply_robot_values,
    apply_values,
    parse_path,
    sample_seed,
    split_values,
)
from armbench.util import limits, plugins
from armbench.util.errors import ArmbenchError, DivergenceError, Interrupted, ValidationError
from armbench.util.lock import folder_lock
from armbench.util.procs import bind_to_parent

__all__ = [
    "BatchResult",
    "Job",
    "METRICS",
    "Plan",
    "check_size",
    "execute",
    "executor",
    "load_scenario_doc",
    "monte_carlo",
    "run_batch",
    "sweep",
]

# the per-joint metrics of Result.metrics(), in table order (compensation_time is null in
# a run without a disturbance)
METRICS = (
    "rms", "rsd", "ia", "max_abs", "iae", "ise", "itae", "effort", "energy_J",
    "saturated_fraction", "compensation_time",
)  # fmt: skip

# Metrics whose NaN means "does not apply to this joint" (energy_J: a joint without a
# motor), stored as null like a metric the run does not have; any other metric's NaN is
# "not measurable" and stays NaN (armbench.analysis.stats.value_kind).
NAN_MEANS_NOT_APPLICABLE = frozenset({"energy_J"})


@dataclass(frozen=True)
class Plan:
    """What every run of a batch shares. ``doc``: the resolved scenario document (q0/qd0
    filled in when sampled); ``n``: joints; ``trace_points``: the error trace's grid size;
    ``timeseries``: a folder to save every run's full Result in (None: not kept);
    ``plugins``: outside modules each run imports first (default: those this process
    was asked for, :func:`armbench.util.plugins.required`: ``--plugin``), so that a
    spawned or remote worker knows their controllers, arms and events before it reads
    the document (whose own ``plugins`` the loader imports)."""

    doc: dict[str, Any]
    n: int
    base_dir: str = "."
    trace_points: int = 241
    timeseries: str | None = None
    plugins: tuple[str, ...] = field(default_factory=plugins.required)

    @property
    def labels(self) -> list[str]:
        return [c["label"] for c in self.doc["controllers"]]

    def grid(self) -> np.ndarray:
        return np.linspace(0.0, float(self.doc["duration"]), self.trace_points)


@dataclass(frozen=True)
class Job:
    """One run: ``point`` (sweep point or tuning trial), ``sample`` (plant sample id),
    ``controller`` (index into the document's controllers), the key-path ``values`` it
    sets, and the sensor-noise ``seed``."""

    point: int
    sample: int
    controller: int
    seed: int
    values: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""

    @property
    def run_id(self) -> str:
        return f"p{self.point}-s{self.sample}-c{self.controller}"


def load_scenario_doc(scenario: Any) -> tuple[dict[str, Any], str]:
    """(resolved document, base folder) of a path, a document dict or a ScenarioSet."""
    from armbench.io.scenarios import ScenarioSet, load_document, load_file

    if isinstance(scenario, ScenarioSet):
        return copy.deepcopy(scenario.doc), "."
    if isinstance(scenario, str | os.PathLike):
        p = Path(scenario)
        return load_file(p).doc, str(p.resolve().parent)
    if isinstance(scenario, Mapping):
        return load_document(copy.deepcopy(dict(scenario))).doc, "."
    raise ValidationError(
        "scenario", f"must be a path, a document or a ScenarioSet, got {scenario!r}"
    )


def _one_controller(
    doc: Mapping[str, Any], values: Mapping[str, Any], k: int, n: int
) -> dict[str, Any]:
    """The document with ``values`` set, keeping controller ``k`` only (its key paths
    ``controllers[k]...`` apply; those of other controllers don't concern this run)."""
    mine = {}
    for path, v in values.items():
        tok = parse_path(path)
        if tok[0] == "controllers" and tok[1] != k:
            continue
        mine[path] = v
    out = apply_values(doc, mine, n)
    out["controllers"] = [out["controllers"][k]]
    return out


def execute(plan: Plan, job: Job) -> tuple[dict[str, Any], np.ndarray | None]:
    """Run one job: (table row, error trace on ``plan.grid()`` or None)."""
    from armbench.io.scenarios import load_document
    from armbench.sim.simulate import simulate

    # before anything else: a worker started afresh (spawned, or dask's) has imported
    # nothing of the parent's (a module imported already is not imported again). One that
    # cannot import them is refused here, not recorded as a failed run: the batch's
    # parent has loaded the document, so what is missing is the worker's installation
    plugins.use(plan.plugins)
    plugins.use(plan.doc.get("plugins", ()))
    t0 = time.perf_counter()
    label = job.label or plan.labels[job.controller]
    row: dict[str, Any] = {
        "run_id": job.run_id,
        "point": job.point,
        "sample": job.sample,
        "controller": label,
        "seed": job.seed,
    }
    for k, v in job.values.items():
        row[k] = json.dumps(list(v)) if isinstance(v, list | tuple) else v  # arrays as text
    status, message, trace = "ok", "", None
    metrics: dict[str, Any] = {}
    try:
        doc_v, rob_v = split_values(job.values)
        doc = _one_controller(plan.doc, doc_v, job.controller, plan.n)
        doc["seed"] = int(job.seed)
        sc = load_document(doc, base_dir=plan.base_dir).scenarios[0]
        if rob_v:
            sc = sc.replace(robot=apply_robot_values(sc.robot, rob_v))
        res = simulate(sc)
        metrics = res.metrics()
        grid = plan.grid()
        e = res.q_ref - res.q
        trace = np.stack([np.interp(grid, res.t, e[:, j]) for j in range(e.shape[1])], axis=1)
        if plan.timeseries:
            res.save(Path(plan.timeseries) / job.run_id)
    except DivergenceError as e:
        status, message = "diverged", str(e)
    except ArmbenchError as e:
        status, message = "error", f"{type(e).__name__}: {e}"
    except Exception as e:  # a bug in one run must not end a batch of thousands
        status, message = "error", f"unexpected {type(e).__name__}: {e}"
    for m in METRICS:
        v = metrics.get(m)
        a = (
            np.full(plan.n, np.nan)
            if v is None
            else np.broadcast_to(np.asarray(v, float), (plan.n,))
        )
        for j in range(plan.n):
            x = float(a[j])
            if math.isnan(x) and (v is None or m in NAN_MEANS_NOT_APPLICABLE):
                row[f"{m}_{j}"] = None  # no value (failed, or does not apply): null
            else:
                row[f"{m}_{j}"] = x  # a number; inf: never; NaN: not measurable
    row["status"] = status
    row["message"] = message
    row["elapsed_s"] = time.perf_counter() - t0
    return row, trace


def _execute_packed(args: tuple[Plan, Job]) -> tuple[dict[str, Any], np.ndarray | None]:
    return execute(*args)


# --------------------------------------------------------------------------- executors


class Executor:
    """Runs ``execute`` over jobs; results come in completion order."""

    workers: int = 1
    name: str = "serial"

    def imap(self, plan: Plan, jobs: Sequence[Job]) -> Iterator[tuple[dict[str, Any], Any]]:
        for j in jobs:
            yield execute(plan, j)

    def close(self) -> None:
        pass

    def abort(self) -> None:
        """Stop at once (an interrupt); by default the same as :meth:`close`."""
        self.close()

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class PoolExecutor(Executor):
    """A local pool of ``workers`` processes (fork where the platform has it)."""

    name = "pool"

    def __init__(self, workers: int):
        import concurrent.futures as cf
        import multiprocessing as mp

        self.workers = workers
        methods = mp.get_all_start_methods()
        ctx = mp.get_context("fork" if "fork" in methods else "spawn")
        # each worker dies with this process, whatever ends it (SIGKILL included), and
        # holds neither its Ctrl-C nor its stdout
        self.pool = cf.ProcessPoolExecutor(
            max_workers=workers,
            mp_context=ctx,
            initializer=bind_to_parent,
            initargs=(os.getpid(),),
        )

    def imap(self, plan: Plan, jobs: Sequence[Job]) -> Iterator[tuple[dict[str, Any], Any]]:
        import concurrent.futures as cf

        it = iter(jobs)
        window = 4 * self.workers  # a bounded queue: memory stays flat, Ctrl-C stops soon
        pending: set[cf.Future] = set()
        for j in it:
            pending.add(self.pool.submit(execute, plan, j))
            if len(pending) >= window:
                break
        while pending:
            done, pending = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for f in done:
                yield f.result()
                nxt = next(it, None)
                if nxt is not None:
                    pending.add(self.pool.submit(execute, plan, nxt))

    def close(self) -> None:
        self.pool.shutdown(wait=True, cancel_futures=True)

    def abort(self) -> None:
        """End the workers now (an interrupt): the runs in flight are dropped."""
        procs = list((getattr(self.pool, "_processes", None) or {}).values())
        self.pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(5)
            if p.is_alive():  # pragma: no cover - a worker that ignores SIGTERM
                p.kill()
        # join the pool's manager thread, which sees the dead workers and ends: left
        # running, it races the interpreter's exit hook on the wakeup pipe (a "Bad file
        # descriptor" traceback on stderr after the interrupt's one line)
        self.pool.shutdown(wait=True)


class DaskExecutor(Executor):
    """``dask.distributed``: a running scheduler's address, or ``"local"`` for a
    LocalCluster of ``workers`` single-threaded processes."""

    name = "dask"

    def __init__(self, address: str, workers: int | None = None):
        try:
            from distributed import Client, LocalCluster
        except ImportError as e:  # pragma: no cover - a dependency
            raise ValidationError("dask", f"dask.distributed is not installed: {e}") from e
        self.cluster = None
        if address == "local":
            self.cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                host="127.0.0.1",  # loopback only: the cluster moves pickles
            )
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(address, timeout=30)
            except OSError as e:
                raise ValidationError(
                    "dask", f"cannot reach the scheduler at {address}: {e}"
                ) from e
        self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))

    def imap(self, plan: Plan, jobs: Sequence[Job]) -> Iterator[tuple[dict[str, Any], Any]]:
        from distributed import as_completed

        tag = scenario_hash(plan.doc)[:16]
        futures = [
            self.client.submit(
                execute, plan, j, key=f"armbench-{tag}-{j.run_id}-{id(j)}", pure=False
            )
            for j in jobs
        ]
        for f in as_completed(futures):
            yield f.result()
            f.release()

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def executor(workers: int | None = None, dask: str | None = None) -> Executor:
    """``dask`` (an address or ``"local"``) or ``workers`` local processes (None: one per
    core; 0: this process)."""
    if dask:
        _check_workers(workers, dask)
        return DaskExecutor(dask, workers)
    k = limits.check_workers(workers)
    return Executor() if k == 0 else PoolExecutor(k)


def _check_workers(workers: int | None, dask: str | None) -> None:
    """Local workers (a pool, or ``dask="local"``'s cluster) against the core count; a
    remote cluster has the workers its own machines start."""
    if not dask or dask == "local":
        limits.check_workers(workers)


def _parse_bytes(text: str, env: str) -> int:
    from armbench.sim.simulate import parse_bytes

    return parse_bytes(text, env)


def _format_bytes(b: int) -> str:
    from armbench.sim.simulate import format_bytes

    return format_bytes(b)


# the rows of runs.parquet and their error traces: the batch's end holds them in memory a
# few times over (the traces read back, their percentiles), so this bounds its peak too
RESULT_BYTES = limits.Limit(
    "ARMBENCH_MAX_RESULT_BYTES",
    2 * 2**30,
    "bytes of results",
    parse=_parse_bytes,
    show=_format_bytes,
    example="SIZE (e.g. 8G)",
)


def row_bytes(n: int, labels: Sequence[str], value_bytes: int = 0, trace_points: int = 241) -> int:
    """About what one run costs in ``runs.parquet`` and ``traces.parquet``, uncompressed:
    its ids, label, status and time, ``value_bytes`` of set or sampled values, every
    metric per joint (float64) and the error trace (float32, ``trace_points`` x n)."""
    ids = 4 * 8 + len("p000000-s000000-c00")  # point, sample, seed, elapsed_s; run_id
    label = max((len(s.encode()) for s in labels), default=0)
    return ids + label + 8 + value_bytes + 8 * len(METRICS) * n + 4 * trace_points * n


def check_size(
    doc: Mapping[str, Any],
    n: int,
    field: str,
    runs: int,
    how: str,
    *,
    rows: int | None = None,
    value_bytes: int = 0,
    trace_points: int = 241,
    workers: int | None = None,
    dask: str | None = None,
) -> None:
    """Refuse a batch, naming ``field``, whose local workers, ``runs`` (``how``: the
    arithmetic that gave them), control steps (runs x duration / Ts) or stored rows
    (``rows``, default ``runs``, x :func:`row_bytes`) pass their limits
    (:mod:`armbench.util.limits`). Called with figures computed from the spec, before a
    job is built or a worker forked."""
    _check_workers(workers, dask)
    limits.RUNS.check(field, runs, how)
    duration, Ts = float(doc["duration"]), float(doc["Ts"])
    steps = max(1, round(duration / Ts))
    limits.STEPS.check(field, runs * steps, f"{runs} runs x {duration:g} s / Ts {Ts:g} s")
    rows = runs if rows is None else rows
    per_row = row_bytes(n, [c["label"] for c in doc["controllers"]], value_bytes, trace_points)
    RESULT_BYTES.check(
        field,
        rows * per_row,
        f"{rows} rows x {per_row} bytes ({len(METRICS)} metrics and a {trace_points}-point "
        f"error trace per joint, {_count(n, 'joint')})",
    )


def warm(plan: Plan) -> None:
    """Compile (or load from numba's on-disk cache) every controller's loop here, on a
    run of a few samples, so forked workers start with the kernels ready."""
    from armbench.io.scenarios import load_document
    from armbench.sim.simulate import simulate

    Ts = float(plan.doc["Ts"])
    for k in range(len(plan.doc["controllers"])):
        doc = _one_controller(plan.doc, {}, k, plan.n)
        try:
            sset = load_document(doc, base_dir=plan.base_dir, duration=10 * Ts)
            simulate(sset.scenarios[0])
        except ArmbenchError:
            pass  # the batch itself records the failure


# --------------------------------------------------------------------------- batches


def _schema(plan: Plan, value_paths: Sequence[str], value_kinds: Mapping[str, str]) -> Any:
    import pyarrow as pa

    fields = [
        ("run_id", pa.string()),
        ("point", pa.int64()),
        ("sample", pa.int64()),
        ("controller", pa.string()),
        ("seed", pa.int64()),
    ]
    types = {"string": pa.string(), "int": pa.int64()}
    for p in value_paths:
        fields.append((p, types.get(value_kinds.get(p, ""), pa.float64())))
    for m in METRICS:
        fields += [(f"{m}_{j}", pa.float64()) for j in range(plan.n)]
    fields += [("status", pa.string()), ("message", pa.string()), ("elapsed_s", pa.float64())]
    return pa.schema(fields)


@dataclass
class BatchResult:
    """A finished batch: its folder, the runs table (pyarrow) and, when kept, the error
    envelopes. ``summary()`` and ``compare()`` are :mod:`armbench.analysis.stats` on it."""

    path: Path
    table: Any
    manifest: dict[str, Any]
    wall_s: float = math.nan
    executed: int = 0

    @property
    def envelopes(self) -> Any:
        import pyarrow.parquet as pq

        p = self.path / "envelopes.parquet"
        return pq.read_table(p) if p.exists() else None

    def to_pandas(self) -> Any:
        return self.table.to_pandas()

    def summary(
        self, metrics: Sequence[str] = ("rms", "max_abs", "iae"), **kw: Any
    ) -> dict[str, Any]:
        from armbench.analysis.stats import summarize

        return summarize(self.table, metrics=metrics, **kw)

    def compare(self, metric: str = "rms", **kw: Any) -> list[dict[str, Any]]:
        from armbench.analysis.stats import paired

        return paired(self.table, metric=metric, **kw)

    def failures(self) -> int:
        return sum(s != "ok" for s in self.table.column("status").to_pylist())


Progress = Callable[[dict[str, Any], int, int], Any]


def run_batch(
    plan: Plan,
    jobs: Sequence[Job],
    out: str | os.PathLike[str],
    manifest: Mapping[str, Any],
    *,
    value_kinds: Mapping[str, str] | None = None,
    workers: int | None = None,
    dask: str | None = None,
    progress: Progress | None = None,
    ex: Executor | None = None,
    note: Callable[[str], Any] | None = None,
) -> BatchResult:
    """Run the jobs the folder ``out`` does not hold yet; store rows as they finish;
    write the final table. ``progress(row, done, total)`` after each run. The folder's
    lock (:func:`armbench.util.lock.folder_lock`) is held throughout: a second writer is
    refused; a stale lock is taken over and ``note`` told."""
    if ex is None:
        _check_workers(workers, dask)  # before warm(), which runs ahead of the fork
    value_paths: list[str] = []
    for j in jobs:
        for k in j.values:
            if k not in value_paths:
                value_paths.append(k)
    schema = _schema(plan, value_paths, value_kinds or {})
    with folder_lock(out, "out", note=note):  # one writer per batch folder
        return _run_batch(plan, jobs, out, manifest, schema, workers, dask, progress, ex)


def _run_batch(
    plan: Plan,
    jobs: Sequence[Job],
    out: str | os.PathLike[str],
    manifest: Mapping[str, Any],
    schema: Any,
    workers: int | None,
    dask: str | None,
    progress: Progress | None,
    ex: Executor | None,
) -> BatchResult:
    store = BatchStore(out)
    h = scenario_hash(plan.doc)
    store.open(
        {"scenario_hash": h, "scenario_name": plan.doc.get("name", ""), **manifest},
        plan.doc,
        schema,
    )
    todo = [j for j in jobs if j.run_id not in store.done]
    total = len(jobs)
    done = total - len(todo)
    t0 = time.perf_counter()
    own = ex is None
    if todo:
        if own and (dask == "local" or not dask and (workers is None or workers > 0)):
            warm(plan)  # before the fork (or the on-disk cache for LocalCluster's spawns)
        ex = ex if ex is not None else executor(workers, dask)
        stopped = False
        try:
            for row, trace in ex.imap(plan, todo):
                store.add(row, trace)
                done += 1
                if progress is not None:
                    progress(row, done, total)
        except KeyboardInterrupt as e:  # Ctrl-C, or SIGTERM read as one
            stopped = True
            store.flush()
            if own:
                ex.abort()
            raise Interrupted(
                f"{len(store.done)} of {total} runs stored in {store.path} are kept; "
                "the same command resumes",
                signum=getattr(e, "signum", 2),
            ) from None
        finally:
            if not stopped:
                store.flush()
                if own:
                    ex.close()
    table = store.finalize([j.run_id for j in jobs], plan.grid())
    return BatchResult(
        store.path, table, store.manifest(), time.perf_counter() - t0, executed=len(todo)
    )


def _out(out: str | os.PathLike[str] | None, kind: str) -> Path:
    return Path(out) if out is not None else Path(tempfile.mkdtemp(prefix=f"armbench-{kind}-"))


def _controller_indices(
    doc: Mapping[str, Any], controllers: Iterable[str | int] | None
) -> list[int]:
    labels = [c["label"] for c in doc["controllers"]]
    if controllers is None:
        return list(range(len(labels)))
    out = []
    for c in controllers:
        if isinstance(c, int) and 0 <= c < len(labels):
            out.append(c)
        elif c in labels:
            out.append(labels.index(c))
        else:
            raise ValidationError(
                "controller", f"unknown controller {c!r}; labels: {', '.join(labels)}"
            )
    return out


def bind(
    scenario: Any, uncertainty: Uncertainty | Mapping[str, Any] | None
) -> tuple[BoundUncertainty, str]:
    """Resolve the scenario and check the uncertainty against it (before any run)."""
    doc, base = load_scenario_doc(scenario)
    unc = uncertainty if isinstance(uncertainty, Uncertainty) else Uncertainty.parse(uncertainty)
    return unc.bind(doc, base_dir=base), base


def value_kinds(bound: BoundUncertainty) -> dict[str, str]:
    """The table column kind of each sampled key path: ``"int"`` (int64) for an integer
    field (``sensors.delay``, ``sensors.bits``, ``plant.substeps``, ``events[i].joint``,
    ``encoder_counts``), float64 otherwise."""
    return {p.path: "int" for p in bound.params if p.integer}


def sample_jobs(
    bound: BoundUncertainty,
    controllers: Sequence[int],
    sample_ids: Iterable[int],
    *,
    seed: int,
    stream: int = 0,
    point: int = 0,
    fixed: Mapping[str, Any] | None = None,
) -> list[Job]:
    """One job per (sample, controller): sample ``i``'s values and noise seed are pure
    functions of (seed, stream, i); ``fixed`` values (a sweep point, a trial's gains)
    are set on top."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValidationError("seed", f"must be an integer >= 0, got {seed!r}")
    jobs = []
    for i in sample_ids:
        vals = bound.values(seed, i, stream)
        if fixed:
            vals = {**vals, **fixed}
        s = sample_seed(seed, stream, i)
        jobs += [Job(point, i, k, s, vals) for k in controllers]
    return jobs


def monte_carlo(
    scenario: Any,
    uncertainty: Uncertainty | Mapping[str, Any] | None = None,
    samples: int = 100,
    *,
    seed: int = 0,
    out: str | os.PathLike[str] | None = None,
    controllers: Iterable[str | int] | None = None,
    workers: int | None = None,
    dask: str | None = None,
    progress: Progress | None = None,
    stream: int = 0,
    trace_points: int = 241,
    timeseries: bool = False,
) -> BatchResult:
    """``samples`` plant samples of ``uncertainty`` x every controller of ``scenario``.

    ``scenario``: a path, a document dict or a ScenarioSet; ``uncertainty``: an
    :class:`Uncertainty` or a mapping key path -> distribution (checked before any run).
    ``out``: the batch folder (a new temporary one if None; an existing one of the same
    batch is resumed). ``controllers``: labels or indices (default all). ``stream``
    separates independent sample sets of one seed (tuning uses 0 to train, 1 held out).
    """
    check_count("samples", samples)
    bound, base = bind(scenario, uncertainty)
    idx = _controller_indices(bound.doc, controllers)
    check_size(
        bound.doc,
        bound.n,
        "samples",
        samples * len(idx),
        f"{samples} samples x {_count(len(idx), 'controller')}",
        value_bytes=8 * len(bound.params),
        trace_points=trace_points,
        workers=workers,
        dask=dask,
    )
    target = _out(out, "mc")
    plan = Plan(
        bound.doc,
        bound.n,
        base,
        trace_points,
        str(target / "timeseries") if timeseries else None,
    )
    jobs = sample_jobs(bound, idx, range(samples), seed=seed, stream=stream)
    manifest = {
        "kind": "mc",
        "seed": seed,
        "stream": stream,
        "uncertainty": {p.path: p.dist.text() for p in bound.params},
        "controllers": [plan.labels[k] for k in idx],
        "samples": samples,
    }
    return run_batch(
        plan,
        jobs,
        target,
        manifest,
        value_kinds=value_kinds(bound),
        workers=workers,
        dask=dask,
        progress=progress,
    )


def sweep(
    scenario: Any,
    axes: Mapping[str, Sequence[Any]],
    *,
    uncertainty: Uncertainty | Mapping[str, Any] | None = None,
    samples: int = 1,
    seed: int = 0,
    out: str | os.PathLike[str] | None = None,
    controllers: Iterable[str | int] | None = None,
    workers: int | None = None,
    dask: str | None = None,
    progress: Progress | None = None,
    trace_points: int = 241,
) -> BatchResult:
    """A grid over key paths: ``axes`` maps a key path to its values (numbers, or whole
    arrays such as ``[[100, 100, 80], [200, 200, 160]]`` for a gain vector); every
    combination is a point (row-major, the first axis slowest), run on ``samples`` plant
    samples (sample 0 of no uncertainty is the nominal plant). When every axis lies in
    one controller's table, only that controller runs unless ``controllers`` says
    otherwise."""
    import itertools

    if not axes:
        raise ValidationError("sweep", "give at least one axis (--set PATH=[v1, v2, ...])")
    check_count("samples", samples)
    from armbench.io.scenarios import load_document

    bound, base = bind(scenario, uncertainty)
    doc = bound.doc
    robot = load_document(copy.deepcopy(doc), base_dir=base).scenarios[0].robot
    kinds = value_kinds(bound)
    for path, vals in axes.items():
        if not isinstance(vals, list | tuple) or not vals:
            raise ValidationError(path, f"a sweep axis needs a list of values, got {vals!r}")
        nominal = _check_axis(doc, robot, path, bound.n)
        kinds.pop(path, None)
        if any(isinstance(v, list | tuple) for v in vals):
            kinds[path] = "string"
        elif isinstance(nominal, int) and all(isinstance(v, int) for v in vals):
            kinds[path] = "int"  # an integer field set to integers (the loader checks)
    if controllers is None:
        heads = {parse_path(p)[:2] for p in axes}
        if all(h[0] == "controllers" for h in heads) and len({h[1] for h in heads}) == 1:
            controllers = [next(iter(heads))[1]]
    idx = _controller_indices(doc, controllers)
    points = math.prod(len(v) for v in axes.values())
    values = {p.path: 8 for p in bound.params}
    for path, vals in axes.items():  # an array is stored as JSON text
        values[path] = max(len(json.dumps(v)) if isinstance(v, list | tuple) else 8 for v in vals)
    check_size(
        doc,
        bound.n,
        "axes" if points >= samples else "samples",
        points * samples * len(idx),
        f"{' x '.join(str(len(v)) for v in axes.values())} values of "
        f"{', '.join(axes)} = {_count(points, 'point')} x {_count(samples, 'sample')} x "
        f"{_count(len(idx), 'controller')}",
        value_bytes=sum(values.values()),
        trace_points=trace_points,
        workers=workers,
        dask=dask,
    )
    grid = list(itertools.product(*axes.values()))
    # each point's values checked on the loader before any run
    for p, combo in enumerate(grid):
        vals = dict(zip(axes, combo, strict=True))
        doc_v, rob_v = split_values(vals)
        try:
            load_document(apply_values(doc, doc_v, bound.n), base_dir=base)
            apply_robot_values(robot, rob_v)
        except ValidationError as e:
            raise ValidationError(e.field, f"sweep point {p} ({vals}): {e}") from e
    target = _out(out, "sweep")
    plan = Plan(doc, bound.n, base, trace_points)
    jobs = []
    for p, combo in enumerate(grid):
        fixed = dict(zip(axes, combo, strict=True))
        jobs += sample_jobs(bound, idx, range(samples), seed=seed, point=p, fixed=fixed)
    manifest = {
        "kind": "sweep",
        "seed": seed,
        "axes": {k: list(v) for k, v in axes.items()},
        "uncertainty": {p.path: p.dist.text() for p in bound.params},
        "controllers": [plan.labels[k] for k in idx],
        "samples": samples,
    }
    return run_batch(
        plan,
        jobs,
        target,
        manifest,
        value_kinds=kinds,
        workers=workers,
        dask=dask,
        progress=progress,
    )


def check_count(name: str, v: Any, least: int = 1) -> None:
    """A count option (samples, trials): an integer of at least ``least``."""
    if not (isinstance(v, int) and not isinstance(v, bool) and v >= least):
        what = "a positive integer" if least == 1 else f"an integer >= {least}"
        raise ValidationError(name, f"must be {what}, got {v!r}")


def _count(k: int, what: str) -> str:
    return f"{k} {what}" + ("" if k == 1 else "s")


def _check_axis(doc: Mapping[str, Any], robot: Any, path: str, n: int) -> Any:
    from armbench.batch.uncertainty import nominal_value

    return nominal_value(dict(doc), path, n, robot=robot, allow_array=True)
