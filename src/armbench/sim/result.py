"""Simulation results: arrays over time, with a typed summary of the run that produced them.

A :class:`Result` holds the logged signals and a :class:`RunSummary`: plain, serialisable data
describing the scenario (robot, controller and its parameters, reference, events with their
end times, sensors, plant options, seed, software versions). A live run and the same run read
back from disk carry equal summaries, so every consumer (metrics, report, figures, CLI) reads
``result.summary`` and nothing else: one code path for live and stored results.

``Result.save(dir)`` writes ``timeseries.parquet`` (one column per signal and joint, e.g.
``q_0``, ``tau_2``, and ``controller_sample``) and ``result.json`` (the summary,
the controller's statistics and ``meta``); each file is written atomically.
:func:`load_result` reads them back. A result holds no wall-clock time: it is reproducible
data (see :mod:`armbench.sim.timing` for the opt-in measurement of compute time).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping
from dataclasses import InitVar, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from armbench.model.chain import ArmSketch
from armbench.util.atomic import atomic_write, atomic_write_text
from armbench.util.json import plain

__all__ = ["SIGNALS", "Result", "RunSummary", "jsonable", "load_result", "scenario_summary"]

SIGNALS = (
    "q",
    "qd",
    "qdd",
    "q_ref",
    "qd_ref",
    "qdd_ref",
    "q_meas",
    "command",
    "tau",
    "voltage",
    "current",
    "disturbance",
    "saturated",
)

RESULT_FORMAT = 2  # result.json layout: 2 = "summary" (RunSummary.to_dict()); 1 = "scenario"

# the largest array a summary spells out; a bigger one (a sampled reference) is described
_MAX_LISTED = 64


def jsonable(x: Any) -> Any:
    """Plain JSON data for result files and summaries (:func:`armbench.util.json.plain`),
    keeping non-finite floats: a gain of inf reads back as inf (``result.json`` writes
    ``Infinity``, as Python's json module reads and writes it)."""
    return plain(x, keep_nonfinite=True)


def _described(v: Any) -> Any:
    """A parameter value for a summary: a model (Robot) or a nested controller by name,
    large arrays by shape, everything else as plain data."""
    if hasattr(v, "links") or hasattr(v, "model"):
        return getattr(v, "name", None) or type(v).__name__
    if isinstance(v, np.ndarray) and v.size > _MAX_LISTED:
        return f"array of shape {list(v.shape)}"
    return jsonable(v)


def _public_fields(obj: Any) -> dict[str, Any]:
    """A dataclass's fields, or an object's public attributes (trajectories set theirs
    in ``__init__``)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    try:
        attrs = vars(obj)
    except TypeError:  # a slotted object: nothing to list
        return {}
    return {k: v for k, v in attrs.items() if not k.startswith("_")}


def _event_dict(ev: Any, controller_Ts: float) -> dict[str, Any]:
    """One event as plain data: ``kind``, ``t``, its fields and, for an event that lasts,
    ``t_end`` [s] (from the event's own ``end(controller_Ts)``, else ``t`` plus its
    ``width`` or ``duration``)."""
    d: dict[str, Any] = {"kind": str(getattr(ev, "kind", type(ev).__name__)), "t": float(ev.t)}
    for k, v in _public_fields(ev).items():
        if k not in d:
            d[k] = _described(v)
    end = getattr(ev, "end", None)
    if callable(end):
        d["t_end"] = float(end(controller_Ts))
    else:
        for f in ("width", "duration"):
            if isinstance(d.get(f), int | float) and not isinstance(d[f], bool):
                d["t_end"] = d["t"] + float(d[f])
                break
    return d


@lru_cache(maxsize=1)
def software_versions() -> dict[str, str]:
    """Versions of the packages a run's numbers depend on ("absent" when not installed)."""
    from importlib import metadata
    from platform import python_version

    from armbench.util.version import __version__

    out = {"armbench": __version__, "python": python_version()}
    for dist in ("numpy", "numba", "pin", "scipy", "osqp"):
        try:
            out["pinocchio" if dist == "pin" else dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out["pinocchio" if dist == "pin" else dist] = "absent"
    return out


@dataclass(frozen=True, eq=False)
class RunSummary:
    """What a run was, as plain data: the same for a live result and for one read back.

    name: the scenario's name; robot: the arm's name; n: joints; joints: ``{"name",
    "unit"}`` per joint ("rad" or "m"); controller: ``{"name", "class", "params"}`` (its
    dataclass fields; a model by name); controller_Ts: its period [s]; reference: ``{"class",
    ...}`` and the trajectory's parameters; duration, Ts: run length and loop period [s];
    events: ``{"kind", "t", ..., "t_end"}`` per event (``t_end`` for events that last);
    sensors, plant: their options; environment, force_sensor: the contact's description
    (``{}`` without contact; an environment a class name and its fields); q0, qd0: the
    initial state when given (else None: the reference at 0); seed; versions:
    :func:`software_versions` of the run.

    Every value is plain JSON data (treat it as read-only). Equality and hashing compare
    the canonical JSON text (:meth:`to_json`), so NaN parameters compare equal.
    """

    name: str = ""
    robot: str = ""
    n: int = 0
    joints: tuple[dict[str, str], ...] = ()
    controller: dict[str, Any] = field(default_factory=dict)
    controller_Ts: float = math.nan
    reference: dict[str, Any] = field(default_factory=dict)
    duration: float = math.nan
    Ts: float = math.nan
    events: tuple[dict[str, Any], ...] = ()
    sensors: dict[str, Any] = field(default_factory=dict)
    plant: dict[str, Any] = field(default_factory=dict)
    environment: dict[str, Any] = field(default_factory=dict)
    force_sensor: dict[str, Any] = field(default_factory=dict)
    q0: tuple[float, ...] | None = None
    qd0: tuple[float, ...] | None = None
    seed: int = 0
    versions: dict[str, str] = field(default_factory=dict)

    @classmethod
    def from_scenario(cls, sc: Any) -> RunSummary:
        """The summary of a live :class:`~armbench.sim.simulate.Scenario`."""
        ctrl, robot = sc.controller, sc.robot
        params = {k: _described(v) for k, v in _public_fields(ctrl).items()}
        ref = sc.reference
        reference = {"class": type(ref).__name__}
        reference.update({k: _described(v) for k, v in _public_fields(ref).items()})
        ctrl_Ts = float(ctrl.Ts)
        return cls(
            name=str(sc.name),
            robot=str(robot.name),
            n=int(robot.n),
            joints=tuple(
                {"name": str(lk.name), "unit": "m" if lk.joint_type == "prismatic" else "rad"}
                for lk in robot.links
            ),
            controller={
                "name": str(getattr(ctrl, "name", "")),
                "class": type(ctrl).__name__,
                "params": params,
            },
            controller_Ts=ctrl_Ts,
            reference=reference,
            duration=float(sc.duration),
            Ts=float(sc.Ts),
            events=tuple(_event_dict(ev, ctrl_Ts) for ev in sc.events),
            sensors=jsonable(_public_fields(sc.sensors)),
            plant=jsonable(_public_fields(sc.plant)),
            environment=_described_object(getattr(sc, "environment", None)),
            force_sensor=_described_object(getattr(sc, "force_sensor", None)),
            q0=None if sc.q0 is None else tuple(float(v) for v in sc.q0),
            qd0=None if sc.qd0 is None else tuple(float(v) for v in sc.qd0),
            seed=int(sc.seed),
            versions=dict(software_versions()),
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data (lists for tuples); :meth:`from_dict` inverts it."""
        return jsonable({f.name: getattr(self, f.name) for f in dataclasses.fields(self)})

    def to_json(self) -> str:
        """Canonical JSON text (sorted keys): what equality and hashing compare."""
        return json.dumps(self.to_dict(), sort_keys=True, allow_nan=True)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunSummary:
        """A summary from :meth:`to_dict` data, or from the ``"scenario"`` dict that
        results saved before the summary existed (format 1) carry."""
        from armbench.util.errors import ValidationError

        if not isinstance(d, Mapping):
            raise ValidationError("summary", f"must be a dict, got {type(d).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        kw: dict[str, Any] = {k: jsonable(v) for k, v in d.items() if k in known}
        if isinstance(kw.get("reference"), str):  # format 1: the class name only
            kw["reference"] = {"class": kw["reference"]}
        ctrl = kw.get("controller") or {}
        if "controller_Ts" not in kw:  # format 1: the period is among the parameters
            ts = (ctrl.get("params") or {}).get("Ts") if isinstance(ctrl, Mapping) else None
            kw["controller_Ts"] = float(ts) if isinstance(ts, int | float) else math.nan
        events = []
        for ev in kw.get("events") or ():
            ev = dict(ev)
            if "t_end" not in ev and isinstance(ev.get("samples"), int):  # format 1
                ev["t_end"] = float(ev["t"]) + ev["samples"] * kw["controller_Ts"]
            events.append(ev)
        kw["events"] = tuple(events)
        kw["joints"] = tuple(kw.get("joints") or ())
        for k in ("q0", "qd0"):
            if kw.get(k) is not None:
                kw[k] = tuple(float(v) for v in kw[k])
        return cls(**kw)

    @classmethod
    def from_json(cls, text: str) -> RunSummary:
        return cls.from_dict(json.loads(text))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, RunSummary):
            return NotImplemented
        return self.to_json() == other.to_json()

    def __hash__(self) -> int:
        return hash(self.to_json())

    def disturbance_time(self) -> float | None:
        """Onset [s] of the first external torque (``torque_step``/``torque_pulse``) event,
        the start of the disturbance compensation time; None without one."""
        for ev in self.events:
            if ev.get("kind") in ("torque_step", "torque_pulse"):
                return float(ev["t"])
        return None


def _arrow(a: np.ndarray) -> Any:
    """A 1-D numpy column as a pyarrow Array from its buffer: ``pa.array`` would import
    pandas (about a second) to check whether the column is a pandas object."""
    import pyarrow as pa

    a = np.ascontiguousarray(a)
    if a.dtype == np.bool_:
        bits = np.packbits(a, bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), a.size, [None, pa.py_buffer(bits)])
    kind = {"f": pa.float64(), "i": pa.int64()}[a.dtype.kind]
    a = a.astype(np.float64 if a.dtype.kind == "f" else np.int64, copy=False)
    return pa.Array.from_buffers(kind, a.size, [None, pa.py_buffer(a)])


@dataclass
class Result:
    """The outcome of one run. Arrays are (K+1, n) over ``t`` (K+1,), at sample instants:
    q, qd, qdd (true state), q_ref/qd_ref/qdd_ref, q_meas (what the controller saw),
    command (what the controller asked, after power failures), tau (actuator torque at the
    joint), voltage, current, disturbance (external torque), saturated (command or current
    at its limit), controller_samples (True where the controller stepped).

    summary: the :class:`RunSummary` of the run. The simulator passes the live scenario
    as ``scenario=`` (an init-only argument): the summary is built from it here, and the
    result keeps no reference to live objects (robot models, controller state), so it
    pickles small and compares the same as the stored copy. ``scenario=`` also accepts a
    RunSummary or its dict. Wall-clock time is not part of a result (see
    :mod:`armbench.sim.timing`).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    q_meas: np.ndarray
    command: np.ndarray
    tau: np.ndarray
    voltage: np.ndarray
    current: np.ndarray
    disturbance: np.ndarray
    saturated: np.ndarray
    controller_samples: np.ndarray
    summary: RunSummary | None = None
    controller_stats: dict[str, Any] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    # the arm's stick figure (armbench.model.chain.ArmSketch): a report draws any arm from it
    arm: ArmSketch | None = field(default=None, compare=False, repr=False)
    # contact runs (armbench.sim.environment): per sample "F" (K+1, 3) the environment's force
    # on the tool, "F_meas" the force sensor's reading, "x" the tool point, "depth" the
    # penetration; "F_peak" (a 0-d array) the largest |F| over every RK4 stage of the run, the
    # peak an impact shorter than a sample reaches between the samples; save() writes them
    # to contact.parquet and result.json ("contact_peak_N"), load_result() reads them back
    contact: dict[str, np.ndarray] = field(default_factory=dict, compare=False, repr=False)
    scenario: InitVar[Any] = None

    def __post_init__(self, scenario: Any) -> None:
        if scenario is None:
            return
        if self.summary is not None:
            from armbench.util.errors import ValidationError

            raise ValidationError("scenario", "give either scenario= or summary=, not both")
        if isinstance(scenario, RunSummary):
            self.summary = scenario
        elif isinstance(scenario, Mapping):
            self.summary = RunSummary.from_dict(scenario)
        else:
            self.summary = RunSummary.from_scenario(scenario)

    @property
    def n(self) -> int:
        return self.q.shape[1]

    @property
    def e(self) -> np.ndarray:
        """Position error q_ref - q."""
        return self.q_ref - self.q

    @property
    def ed(self) -> np.ndarray:
        """Velocity error qd_ref - qd."""
        return self.qd_ref - self.qd

    @property
    def events(self) -> tuple[dict[str, Any], ...]:
        """The run's events as plain dicts (``summary.events``; empty without a summary)."""
        return () if self.summary is None else self.summary.events

    @property
    def joints(self) -> list[dict[str, str]]:
        """Name and unit ("rad" or "m") of each joint, from the summary (generic names
        ``joint 0``... in "rad" for a result without one)."""
        if self.summary is not None and len(self.summary.joints) == self.n:
            return [dict(j) for j in self.summary.joints]
        return [{"name": f"joint {j}", "unit": "rad"} for j in range(self.n)]

    def metrics(self, t_disturbance: float | None = None) -> dict[str, Any]:
        """Per-joint tracking metrics (RMS, RSD, IA, max |e|, IAE, ISE), effort, energy
        (NaN for a joint without a motor), saturation, and, when a disturbance time is
        given or found among the events (:meth:`RunSummary.disturbance_time`), the
        disturbance compensation time."""
        from armbench.analysis import metrics as M

        out: dict[str, Any] = dict(M.tracking_table(self.q_ref, self.q))
        out["iae"] = M.iae(self.t, self.e)
        out["ise"] = M.ise(self.t, self.e)
        out["itae"] = M.itae(self.t, self.e)
        out["effort"] = M.control_effort(self.t, self.command)
        energy = np.asarray(M.electrical_energy(self.t, self.voltage, self.current), float)
        # a joint without a motor (voltage and current zero throughout) has no electrical
        # energy: NaN (null in JSON, a dash in tables), not a measured 0 J
        no_motor = ~(np.any(self.voltage != 0, axis=0) | np.any(self.current != 0, axis=0))
        out["energy_J"] = np.where(no_motor, np.nan, energy)
        out["saturated_fraction"] = M.saturated_fraction(self.saturated)
        if t_disturbance is None and self.summary is not None:
            t_disturbance = self.summary.disturbance_time()
        if t_disturbance is not None and self.t[0] < t_disturbance < self.t[-1]:
            out["compensation_time"] = M.compensation_time(self.t, self.e, t_disturbance)
        return {k: np.asarray(v) for k, v in out.items()}

    # ------------------------------------------------------------------ storage
    def to_table(self):
        """The signals as a pyarrow Table: ``t``, ``<signal>_<joint>``, ``controller_sample``."""
        import pyarrow as pa

        cols: dict[str, Any] = {"t": self.t}
        for s in SIGNALS:
            a = getattr(self, s)
            for j in range(a.shape[1]):
                cols[f"{s}_{j}"] = a[:, j]
        cols["controller_sample"] = self.controller_samples
        return pa.Table.from_arrays([_arrow(c) for c in cols.values()], names=list(cols))

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the result into folder ``path`` (atomically, file by file)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        d = Path(path)
        d.mkdir(parents=True, exist_ok=True)
        table = self.to_table()
        # lossless and a third smaller than the defaults: full-entropy float signals gain
        # nothing from dictionaries, and zstd over split bytes packs them best
        floats = [f.name for f in table.schema if pa.types.is_floating(f.type)]
        atomic_write(
            d / "timeseries.parquet",
            lambda tmp: pq.write_table(
                table, tmp, compression="zstd", use_dictionary=False, use_byte_stream_split=floats
            ),
        )
        doc = {
            "format": RESULT_FORMAT,
            "n": self.n,
            "summary": None if self.summary is None else self.summary.to_dict(),
            "controller_stats": jsonable(self.controller_stats),
            "meta": jsonable(self.meta),
        }
        if self.arm is not None:
            doc["arm"] = self.arm.to_dict()
        if self.contact:
            atomic_write(
                d / "contact.parquet",
                lambda tmp: pq.write_table(_contact_table(self.contact), tmp, compression="zstd"),
            )
            if "F_peak" in self.contact:
                doc["contact_peak_N"] = float(self.contact["F_peak"])
        atomic_write_text(d / "result.json", json.dumps(doc, indent=2))  # last: complete
        return d

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        import pyarrow.csv as pc

        table = self.to_table()
        return atomic_write(path, lambda tmp: pc.write_csv(table, tmp))


def load_result(path: str | os.PathLike[str]) -> Result:
    """Read a result saved by :meth:`Result.save`: the same arrays, summary,
    controller statistics and meta (a format-1 folder's ``"scenario"`` dict becomes the
    summary).

    A damaged folder is a ValidationError that names the file and what is wrong with it:
    a missing ``result.json`` (the run was not completely written: :meth:`Result.save`
    writes it last), a Parquet file that cannot be read (garbage, truncated), foreign or
    missing columns, non-numeric data, a ``result.json`` that is not UTF-8 JSON holding an
    object, or whose joint count or summary does not fit the data."""
    from armbench.util.errors import ValidationError

    d = Path(path)
    f = d / "timeseries.parquet"
    jf = d / "result.json"
    if not f.is_file():
        raise ValidationError("result", f"no saved result in {d} (missing timeseries.parquet)")
    if not jf.is_file():
        raise ValidationError(str(jf), "missing: the run was not completely written (interrupted?)")
    meta = _read_json(jf)
    table = _read_parquet(f)
    names = table.column_names
    found = sum(1 for c in names if c.startswith("q_") and c[2:].isdigit())
    n = meta.get("n", found)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValidationError(str(jf), f"n must be a joint count >= 1, got {n!r}")
    if found and found != n:
        raise ValidationError(str(jf), f"says n = {n} joints, but {f} holds {found}")
    need = ["t", *(f"{s}_{j}" for s in SIGNALS for j in range(n)), "controller_sample"]
    missing = [c for c in need if c not in names]
    if missing:
        shown = ", ".join(missing[:6]) + (", ..." if len(missing) > 6 else "")
        raise ValidationError(
            str(f),
            f"not an armbench result: missing columns {shown} (it has "
            f"{', '.join(names[:6])}{', ...' if len(names) > 6 else ''})",
        )
    cols: dict[str, np.ndarray] = {}
    for c in need:
        a = table.column(c).to_numpy()
        if a.dtype.kind not in "fiub":
            raise ValidationError(str(f), f"column {c} must be numeric, got {table.column(c).type}")
        cols[c] = a
    kw: dict[str, Any] = {}
    for s in SIGNALS:
        kw[s] = np.column_stack([cols[f"{s}_{j}"].astype(float) for j in range(n)])
    kw["saturated"] = kw["saturated"].astype(bool)
    m = meta.get("meta") or {}
    if not isinstance(m, Mapping):
        raise ValidationError(str(jf), f"meta must be an object, got {type(m).__name__}")
    m = dict(m)
    raw = meta.get("summary", meta.get("scenario"))
    try:
        summary = RunSummary.from_dict(raw) if isinstance(raw, Mapping) else None
    except (TypeError, ValueError, KeyError, AttributeError) as e:
        raise ValidationError(str(jf), f"its summary is malformed: {e}") from None
    if summary is not None and not summary.joints and isinstance(m.get("joints"), list):
        # format 1 reports kept the joint names in meta
        summary = dataclasses.replace(summary, joints=tuple(m.pop("joints")))
    stats = meta.get("controller_stats") or {}
    if not isinstance(stats, Mapping):
        raise ValidationError(str(jf), "controller_stats must be an object")
    arm = meta.get("arm")  # absent in results written before 0.3
    contact = _read_contact(d / "contact.parquet", jf, meta, len(cols["t"]))
    return Result(
        contact=contact,
        t=cols["t"].astype(float),
        controller_samples=cols["controller_sample"].astype(bool),
        summary=summary,
        controller_stats=dict(stats),
        meta=m,
        arm=None if arm is None else ArmSketch.from_dict(arm, f"{jf}: arm"),
        **kw,
    )


# the per-sample contact log: name -> components, one column each (F_x, ..., depth)
CONTACT_SIGNALS = {"F": 3, "F_meas": 3, "x": 3, "depth": 1}


def _contact_table(contact: Mapping[str, np.ndarray]) -> Any:
    import pyarrow as pa

    cols = {}
    for name, m in CONTACT_SIGNALS.items():
        a = np.asarray(contact[name], dtype=float).reshape(len(contact[name]), -1)
        for i in range(m):
            cols[name if m == 1 else f"{name}_{'xyz'[i]}"] = a[:, i]
    return pa.table(cols)


def _read_contact(path: Path, jf: Path, meta: Mapping[str, Any], k: int) -> dict[str, np.ndarray]:
    """The contact log saved beside a result ({} where the run had none)."""
    from armbench.util.errors import ValidationError

    if not path.is_file():
        return {}
    table = _read_parquet(path)
    out: dict[str, np.ndarray] = {}
    for name, m in CONTACT_SIGNALS.items():
        names = [name] if m == 1 else [f"{name}_{c}" for c in "xyz"]
        missing = [c for c in names if c not in table.column_names]
        if missing:
            raise ValidationError(str(path), f"not a contact log: missing columns {missing}")
        a = np.column_stack([table.column(c).to_numpy().astype(float) for c in names])
        if a.shape[0] != k:
            raise ValidationError(str(path), f"has {a.shape[0]} rows, the result {k}")
        out[name] = a[:, 0].copy() if m == 1 else a
    peak = meta.get("contact_peak_N")
    if peak is not None:
        if isinstance(peak, bool) or not isinstance(peak, int | float):
            raise ValidationError(str(jf), f"contact_peak_N must be a number, got {peak!r}")
        out["F_peak"] = np.array(float(peak))
    return out


def _described_object(obj: Any) -> dict[str, Any]:
    """A scenario part (environment, force sensor) as plain data: its class and fields."""
    if obj is None:
        return {}
    return {"class": type(obj).__name__, **jsonable(_public_fields(obj))}


def _read_json(path: Path) -> dict[str, Any]:
    """A JSON object from ``path``; ValidationError naming the file otherwise."""
    from armbench.util.errors import ValidationError

    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise ValidationError(
            str(path), f"damaged: not UTF-8 text (byte {e.object[e.start]:#04x} at {e.start})"
        ) from None
    try:
        doc = json.loads(text)
    except ValueError as e:
        raise ValidationError(str(path), f"damaged: not valid JSON ({e})") from None
    if not isinstance(doc, dict):
        raise ValidationError(str(path), f"must hold a JSON object, got {type(doc).__name__}")
    return doc


def _read_parquet(path: Path) -> Any:
    """The Parquet table at ``path``; ValidationError naming the file otherwise."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from armbench.util.errors import ValidationError

    try:
        return pq.read_table(path)
    except (pa.ArrowException, OSError, ValueError) as e:
        size = path.stat().st_size
        raise ValidationError(
            str(path), f"damaged: not a readable Parquet file ({size} bytes): {e}"
        ) from None


def scenario_summary(sc: Any) -> dict[str, Any]:
    """``RunSummary.from_scenario(sc).to_dict()``: a scenario as plain data."""
    return RunSummary.from_scenario(sc).to_dict()
