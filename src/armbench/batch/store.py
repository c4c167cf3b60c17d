"""A batch directory: one Parquet table with a row per run, written as runs finish, resumable.

Layout of ``DIR``::

    batch.json              manifest: kind, the scenario's hash, uncertainty, seed, plan
    scenario.resolved.toml  the scenario every run started from
    parts/runs-*.parquet    rows as they finish (one file per flush, each written atomically)
    parts/traces-*.parquet  the tracking error of each run on a coarse time grid
    runs.parquet            the table, sorted (point, sample, controller), once the batch ends
    status.json             "writing", then "complete" with the files it holds then
    .armbench.lock          while a process writes (:mod:`armbench.util.lock`)
    traces.parquet          the error traces, and envelopes.parquet their percentiles over runs
    trials.parquet          (tune) one row per trial

A flush writes a new part through a temporary file and a rename, so a batch killed at any
moment (SIGKILL included) leaves whole parts only; started again, it reads the run ids the
parts hold and runs the others: no run is lost (an unflushed one is run again) and none is
duplicated (a run id is stored once; the final table keeps the first copy of an id). A
directory made for another scenario (its hash differs) or another plan is refused, and so is
one marked complete that lost a file since (named). One process writes a folder at a time
(:func:`armbench.batch.run.run_batch` holds its lock).

The table opens directly in pandas (``pd.read_parquet("DIR/runs.parquet")``), polars
(``pl.read_parquet("DIR/runs.parquet")``) and DuckDB
(``SELECT ... FROM 'DIR/runs.parquet'``); while a batch runs, ``DIR/parts/runs-*.parquet``
holds the rows so far.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from armbench.util.atomic import atomic_write, atomic_write_text
from armbench.util.errors import ValidationError
from armbench.util.json import plain
from armbench.util.lock import LOCK, refuse_links

__all__ = ["BatchStore", "scenario_hash", "FORMAT"]

FORMAT = 1
STATUS = "status.json"
FINAL = ("runs.parquet", "traces.parquet", "envelopes.parquet")
PERCENTILES = (5, 25, 50, 75, 95)


def scenario_hash(doc: Mapping[str, Any]) -> str:
    """sha256 of the resolved scenario document as canonical JSON (sorted keys)."""
    text = json.dumps(plain(doc, keep_nonfinite=True), sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _why(e: BaseException) -> str:
    """The first line of a reader's complaint (Arrow's can run on with a schema dump)."""
    return (str(e).strip().splitlines() or [type(e).__name__])[0][:200]


def read_json_object(path: Path, what: str = "a JSON object") -> dict[str, Any]:
    """A folder's JSON file (``batch.json``), or a ValidationError naming it as damaged."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:  # UnicodeDecodeError and JSONDecodeError too
        raise ValidationError(
            str(path), f"damaged: not valid JSON ({_why(e)}); run the batch into a new folder"
        ) from None
    if not isinstance(doc, dict):
        raise ValidationError(
            str(path),
            f"damaged: must hold {what}, holds {type(doc).__name__}; "
            "run the batch into a new folder",
        )
    return doc


def _is_num(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def read_trials(path: Path) -> list[dict[str, Any]]:
    """A tuning's ``trials.jsonl``: one JSON object a line (``trial``, ``params``,
    ``value``); a last line cut by a kill ends the list (that trial runs again), any
    other damage is a ValidationError naming the file and the line."""
    if not path.exists():
        return []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, ValueError) as e:
        raise ValidationError(
            str(path), f"damaged: not UTF-8 text ({_why(e)}); run the tuning into a new folder"
        ) from None
    out: list[dict[str, Any]] = []
    for k, line in enumerate(lines):
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            if k == len(lines) - 1:
                break  # a line cut by a kill: that trial runs again
            rec = None
        ok = (
            isinstance(rec, dict)
            and isinstance(rec.get("trial"), int)
            and isinstance(rec.get("params"), dict)
            and all(map(_is_num, rec["params"].values()))
            and _is_num(rec.get("value"))
        )
        if not ok:
            raise ValidationError(
                f"{path}:{k + 1}",
                "damaged: each line must be a JSON object with trial (an integer), params "
                "(a table of numbers) and value (a number); run the tuning into a new folder",
            )
        out.append(rec)
    return out


def read_parquet(path: Path, columns: Sequence[str] | None = None, need: Sequence[str] = ()) -> Any:
    """A folder's Parquet table, or a ValidationError naming the file as damaged (not
    Parquet, truncated, empty, or without the columns ``need`` names)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    hint = (
        "remove it (its runs run again)"
        if path.parent.name == "parts"
        else "restore it, or run the batch into a new folder"
    )
    try:
        names = pq.read_schema(path).names
        missing = [c for c in (*need, *(columns or ())) if c not in names]
        if missing:
            raise ValidationError(
                str(path), f"damaged: no column {', '.join(missing)} (not a batch's table); {hint}"
            )
        if len(set(names)) != len(names):
            raise ValidationError(str(path), f"damaged: a column appears twice; {hint}")
        return pq.read_table(path, columns=list(columns) if columns else None)
    except (OSError, pa.ArrowException) as e:
        raise ValidationError(
            str(path), f"damaged: not a readable Parquet table ({_why(e)}); {hint}"
        ) from None


class BatchStore:
    """Rows of a batch on disk. ``open`` checks (or writes) the manifest; ``add`` buffers a
    finished run and flushes every ``flush_rows`` rows or ``flush_s`` seconds."""

    def __init__(self, path: str | os.PathLike[str], *, flush_rows: int = 64, flush_s: float = 1.0):
        self.path = Path(path)
        self.parts = self.path / "parts"
        self.flush_rows, self.flush_s = flush_rows, flush_s
        self._rows: list[dict[str, Any]] = []
        self._traces: list[dict[str, Any]] = []
        self._last = time.monotonic()
        self._seq = 0
        self.schema: Any = None
        self.done: set[str] = set()

    # ---------------------------------------------------------------- manifest
    def open(
        self, manifest: Mapping[str, Any], scenario_doc: Mapping[str, Any], schema: Any
    ) -> None:
        """Create the directory, or check that it belongs to this scenario and plan.

        ``manifest`` must hold ``scenario_hash``; every key but ``samples`` and ``created``
        must equal the stored manifest's, else the directory is refused."""
        from armbench.io.toml import write_document

        self.schema = schema
        mf = self.path / "batch.json"
        manifest = plain({"format": FORMAT, **manifest}, keep_nonfinite=True)
        refuse_links(mf, "out")
        if mf.exists():
            self.check_complete()
            old = read_json_object(mf, "the batch's manifest (a JSON object)")
            if old.get("scenario_hash") != manifest["scenario_hash"]:
                raise ValidationError(
                    "out",
                    f"{self.path} holds a batch of another scenario ({old.get('scenario_name')!r}, "
                    f"hash {str(old.get('scenario_hash'))[:12]}), not this one (hash "
                    f"{manifest['scenario_hash'][:12]}): choose another output folder",
                )
            if manifest.get("samples", 0) < old.get("samples", 0):
                raise ValidationError(
                    "samples",
                    f"{self.path} holds {old['samples']} samples of this batch: ask for at "
                    "least as many (more samples run only the new ones)",
                )
            for k, v in manifest.items():
                if k in ("samples", "created") or old.get(k) == v:
                    continue
                raise ValidationError(
                    "out",
                    f"{self.path} holds a batch with another {k} ({old.get(k)!r}, this one "
                    f"{v!r}): choose another output folder",
                )
            self.done = self.stored_ids()
            if manifest.get("samples", 0) > old.get("samples", 0):
                atomic_write_text(mf, json.dumps({**old, "samples": manifest["samples"]}, indent=2))
        else:
            if self.path.exists() and any(not p.name.startswith(LOCK) for p in self.path.iterdir()):
                raise ValidationError(
                    "out", f"{self.path} exists and is not a batch folder (no batch.json)"
                )
            self.parts.mkdir(parents=True, exist_ok=True)
            write_document(self.path / "scenario.resolved.toml", scenario_doc)
            atomic_write_text(mf, json.dumps(manifest, indent=2) + "\n")
        refuse_links(self.parts, "out")
        self.parts.mkdir(parents=True, exist_ok=True)
        self.mark("writing")

    # ---------------------------------------------------------------- completion
    def status(self) -> dict[str, Any] | None:
        p = self.path / STATUS
        if not p.is_file():
            return None
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise ValidationError(str(p), f"damaged: not valid JSON ({e})") from None
        if not isinstance(doc, dict):
            raise ValidationError(str(p), "damaged: must hold a JSON object")
        return doc

    def check_complete(self) -> None:
        """A folder marked complete must still hold every file it listed then: one that
        lost a file since is refused as damaged, naming it (resuming would silently run
        its runs again, or report fewer)."""
        st = self.status()
        if not st or st.get("complete") is not True:
            return
        for name in st.get("files") or []:
            if not (self.path / str(name)).is_file():
                raise ValidationError(
                    "out",
                    f"{self.path} is damaged: {self.path / str(name)} is missing, though the "
                    f"batch was marked complete ({st.get('updated', '?')}); restore it, or "
                    "run the batch into a new folder",
                )

    def mark(self, state: str) -> None:
        """status.json: ``writing`` while runs are added, ``complete`` (with the files it
        holds) once the table is written."""
        files = [
            n for n in ("batch.json", "scenario.resolved.toml", *FINAL) if (self.path / n).is_file()
        ]
        doc = {
            "format": 1,
            "complete": state == "complete",
            "state": state,
            "files": files if state == "complete" else [],
            "updated": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        }
        atomic_write_text(self.path / STATUS, json.dumps(doc, indent=2) + "\n")

    def manifest(self) -> dict[str, Any]:
        return read_json_object(self.path / "batch.json", "the batch's manifest (a JSON object)")

    # ---------------------------------------------------------------- rows
    def _files(self, prefix: str) -> list[Path]:
        return sorted(self.parts.glob(f"{prefix}-*.parquet")) if self.parts.exists() else []

    def stored_ids(self) -> set[str]:

        ids: set[str] = set()
        for p in [*self._files("runs"), self.path / "runs.parquet"]:
            if p.exists():
                ids.update(read_parquet(p, ["run_id"]).column("run_id").to_pylist())
        return ids

    def add(self, row: Mapping[str, Any], trace: np.ndarray | None = None) -> None:
        if row["run_id"] in self.done:
            return  # a task run twice (a lost worker's retry): stored once
        self.done.add(row["run_id"])
        self._rows.append(dict(row))
        if trace is not None:
            self._traces.append(
                {
                    "run_id": row["run_id"],
                    "point": row["point"],
                    "controller": row["controller"],
                    "e": np.asarray(trace, np.float32).ravel(),
                    "n": int(trace.shape[1]),
                }
            )
        if len(self._rows) >= self.flush_rows or time.monotonic() - self._last >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        self._last = time.monotonic()
        if not self._rows:
            return
        stamp = f"{time.time_ns():020d}-{os.getpid()}-{self._seq:06d}"
        self._seq += 1
        if self._traces:
            tt = pa.table(
                {
                    "run_id": [t["run_id"] for t in self._traces],
                    "point": pa.array([t["point"] for t in self._traces], pa.int64()),
                    "controller": [t["controller"] for t in self._traces],
                    "n": pa.array([t["n"] for t in self._traces], pa.int64()),
                    "e": pa.array([t["e"].tolist() for t in self._traces], pa.list_(pa.float32())),
                }
            )
            atomic_write(
                self.parts / f"traces-{stamp}.parquet", lambda tmp: pq.write_table(tt, tmp)
            )
        table = pa.Table.from_pylist(self._rows, schema=self.schema)
        # the runs part last: a run counts as done once its row is on disk
        atomic_write(self.parts / f"runs-{stamp}.parquet", lambda tmp: pq.write_table(table, tmp))
        self._rows, self._traces = [], []

    # ---------------------------------------------------------------- the table
    def read(self, prefix: str = "runs") -> Any:
        """Every stored row (parts and final table), first copy of each run id."""
        import pyarrow as pa

        files = [self.path / f"{prefix}.parquet", *self._files(prefix)]
        tables = [read_parquet(p, need=["run_id"]) for p in files if p.exists()]
        if not tables:
            return None if self.schema is None or prefix != "runs" else self.schema.empty_table()
        try:
            t = pa.concat_tables(tables, promote_options="permissive")
        except pa.ArrowException as e:
            raise ValidationError(
                str(self.path),
                f"damaged: its {prefix} tables do not fit together ({_why(e)}); "
                "run the batch into a new folder",
            ) from None
        ids = t.column("run_id").to_pylist()
        seen: set[str] = set()
        keep = [i for i, r in enumerate(ids) if not (r in seen or seen.add(r))]
        return t.take(keep) if len(keep) != len(ids) else t

    def finalize(self, order: Sequence[str], grid: np.ndarray | None) -> Any:
        """Write runs.parquet (rows in ``order`` of run ids, planned runs only), traces and
        envelopes; remove the parts. Returns the runs table."""
        import pyarrow.parquet as pq

        self.flush()
        rank = {r: i for i, r in enumerate(order)}
        table = self.read("runs")
        ids = table.column("run_id").to_pylist()
        idx = sorted((rank[r], i) for i, r in enumerate(ids) if r in rank)
        table = table.take([i for _, i in idx])
        atomic_write(self.path / "runs.parquet", lambda tmp: pq.write_table(table, tmp))
        traces = self.read("traces")
        if traces is not None and grid is not None:
            tids = traces.column("run_id").to_pylist()
            tidx = sorted((rank[r], i) for i, r in enumerate(tids) if r in rank)
            traces = traces.take([i for _, i in tidx])
            atomic_write(self.path / "traces.parquet", lambda tmp: pq.write_table(traces, tmp))
            env = envelopes(traces, table, grid)
            atomic_write(self.path / "envelopes.parquet", lambda tmp: pq.write_table(env, tmp))
        for p in [*self._files("runs"), *self._files("traces")]:
            p.unlink(missing_ok=True)
        self.mark("complete")
        return table

    def write_table(self, name: str, rows: Iterable[Mapping[str, Any]]) -> Path:
        import pyarrow as pa
        import pyarrow.parquet as pq

        t = pa.Table.from_pylist([dict(r) for r in rows])
        return atomic_write(self.path / f"{name}.parquet", lambda tmp: pq.write_table(t, tmp))


def envelopes(traces: Any, runs: Any, grid: np.ndarray) -> Any:
    """Percentiles (5, 25, 50, 75, 95) of the tracking error over the runs that finished,
    per (point, controller, joint) at each grid time: a long table."""
    import pyarrow as pa

    ok = {
        r: s == "ok"
        for r, s in zip(
            runs.column("run_id").to_pylist(), runs.column("status").to_pylist(), strict=True
        )
    }
    groups: dict[tuple[int, str], list[np.ndarray]] = {}
    n_of: dict[tuple[int, str], int] = {}
    for rid, point, ctrl, n, e in zip(
        traces.column("run_id").to_pylist(),
        traces.column("point").to_pylist(),
        traces.column("controller").to_pylist(),
        traces.column("n").to_pylist(),
        traces.column("e").to_numpy(zero_copy_only=False),
        strict=True,
    ):
        if ok.get(rid):
            groups.setdefault((point, ctrl), []).append(np.asarray(e, float).reshape(-1, n))
            n_of[(point, ctrl)] = n
    cols: dict[str, list[Any]] = {"point": [], "controller": [], "joint": [], "t": [], "runs": []}
    for p in PERCENTILES:
        cols[f"p{p}"] = []
    for (point, ctrl), es in groups.items():
        stack = np.stack(es)  # runs x T x n
        pct = np.percentile(stack, PERCENTILES, axis=0)  # P x T x n
        for j in range(n_of[(point, ctrl)]):
            T = stack.shape[1]
            cols["point"] += [point] * T
            cols["controller"] += [ctrl] * T
            cols["joint"] += [j] * T
            cols["t"] += grid[:T].tolist()
            cols["runs"] += [len(es)] * T
            for k, p in enumerate(PERCENTILES):
                cols[f"p{p}"] += pct[k, :, j].tolist()
    return pa.table(cols)
