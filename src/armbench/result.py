"""Simulation results: arrays over time, saved as Parquet with the scenario beside them.

``Result.save(dir)`` writes ``timeseries.parquet`` (one column per signal and joint, e.g.
``q_0``, ``tau_2``), ``scenario.json`` (the scenario summary) and ``summary.json``; every
file is written atomically. ``armbench.load_result(dir)`` reads them back.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .io import atomic_write, atomic_write_text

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


@dataclass
class Result:
    """The outcome of one run. Arrays are (K+1, n) over ``t`` (K+1,), at sample instants:
    q, qd, qdd (true state), q_ref/qd_ref/qdd_ref, q_meas (what the controller saw),
    command (what the controller asked, after power failures), tau (actuator torque at the
    joint), voltage, current, disturbance (external torque), saturated (command or current
    at its limit), controller_samples (True where the controller stepped). Wall-clock time
    is not part of a result: see :mod:`armbench.timing`."""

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
    scenario: Any = None
    controller_stats: dict[str, Any] = field(default_factory=dict)
    engine: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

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
    def events(self) -> tuple:
        return () if self.scenario is None else self.scenario.events

    def metrics(self, t_disturbance: float | None = None) -> dict[str, Any]:
        """Per-joint tracking metrics (RMS, RSD, IA, max |e|, IAE, ISE), effort, energy,
        saturation, and, when a disturbance time is given or found among the events, the
        disturbance compensation time."""
        from . import metrics as M

        out: dict[str, Any] = dict(M.tracking_table(self.q_ref, self.q))
        out["iae"] = M.iae(self.t, self.e)
        out["ise"] = M.ise(self.t, self.e)
        out["itae"] = M.itae(self.t, self.e)
        out["effort"] = M.control_effort(self.t, self.command)
        out["energy_J"] = M.electrical_energy(self.t, self.voltage, self.current)
        out["saturated_fraction"] = M.saturated_fraction(self.saturated)
        if t_disturbance is None:
            for ev in self.events:
                if getattr(ev, "kind", "") in ("torque_step", "torque_pulse"):
                    t_disturbance = ev.t
                    break
        if t_disturbance is not None and self.t[0] < t_disturbance < self.t[-1]:
            out["compensation_time"] = M.compensation_time(self.t, self.e, t_disturbance)
        return {k: np.asarray(v) for k, v in out.items()}

    # ------------------------------------------------------------------ storage
    def to_table(self):
        import pyarrow as pa

        cols: dict[str, Any] = {"t": self.t}
        for s in SIGNALS:
            a = getattr(self, s)
            for j in range(a.shape[1]):
                cols[f"{s}_{j}"] = a[:, j]
        cols["controller_sample"] = self.controller_samples
        return pa.table(cols)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the result into folder ``path`` (atomically, file by file)."""
        import pyarrow.parquet as pq

        d = Path(path)
        d.mkdir(parents=True, exist_ok=True)
        table = self.to_table()
        atomic_write(d / "timeseries.parquet", lambda tmp: pq.write_table(table, tmp))
        meta = {
            "n": self.n,
            "engine": self.engine,
            "controller_stats": _jsonable(self.controller_stats),
            "meta": _jsonable(self.meta),
            "scenario": _jsonable(scenario_summary(self.scenario)) if self.scenario else None,
        }
        atomic_write_text(d / "result.json", json.dumps(meta, indent=2))
        return d

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        import pyarrow.csv as pc

        table = self.to_table()
        return atomic_write(path, lambda tmp: pc.write_csv(table, tmp))


def load_result(path: str | os.PathLike[str]) -> Result:
    """Read a result saved by :meth:`Result.save` (the scenario comes back as a summary
    dict in ``result.meta["scenario"]``)."""
    import pyarrow.parquet as pq

    from .errors import ValidationError

    d = Path(path)
    f = d / "timeseries.parquet"
    if not f.is_file():
        raise ValidationError("result", f"no saved result in {d} (missing timeseries.parquet)")
    table = pq.read_table(f)
    meta = json.loads((d / "result.json").read_text()) if (d / "result.json").is_file() else {}
    n = int(
        meta.get("n", sum(1 for c in table.column_names if c.startswith("q_") and c[2:].isdigit()))
    )
    cols = {c: table.column(c).to_numpy() for c in table.column_names}
    kw: dict[str, Any] = {}
    for s in SIGNALS:
        kw[s] = np.column_stack([cols[f"{s}_{j}"] for j in range(n)])
    kw["saturated"] = kw["saturated"].astype(bool)
    m = dict(meta.get("meta") or {})
    m["scenario"] = meta.get("scenario")
    return Result(
        t=cols["t"],
        controller_samples=cols["controller_sample"].astype(bool),
        controller_stats=meta.get("controller_stats") or {},
        engine=meta.get("engine", ""),
        meta=m,
        **kw,
    )


def scenario_summary(sc: Any) -> dict[str, Any]:
    """A plain-data description of a scenario, for storage and reports."""
    from dataclasses import asdict, is_dataclass

    ctrl = sc.controller
    gains = {}
    if is_dataclass(ctrl):
        for k in ctrl.__dataclass_fields__:
            v = getattr(ctrl, k)
            # a model (Robot) or a nested controller is named, not expanded
            gains[k] = (
                getattr(v, "name", str(v)) if hasattr(v, "links") or hasattr(v, "model") else v
            )
    return {
        "name": sc.name,
        "robot": sc.robot.name,
        "controller": {"name": ctrl.name, "class": type(ctrl).__name__, "params": gains},
        "reference": type(sc.reference).__name__,
        "duration": sc.duration,
        "Ts": sc.Ts,
        "plant": asdict(sc.plant),
        "sensors": asdict(sc.sensors),
        "events": [
            {
                "kind": getattr(e, "kind", type(e).__name__),
                **{f: getattr(e, f) for f in e.__dataclass_fields__ if f != "robot"},
            }
            for e in sc.events
        ],
        "seed": sc.seed,
    }


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float | int | str | bool) or x is None:
        return x
    return str(x)
