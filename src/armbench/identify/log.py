"""A measured run to identify from: times, joint positions and joint torques.

Columns (a Parquet or CSV table, joints 0-based as in a result's ``timeseries.parquet``):
``t`` [s], ``q_0 .. q_{n-1}`` [rad or m], ``tau_0 .. tau_{n-1}`` [N m or N], and optionally
``qd_i`` and ``qdd_i`` (used only when the fit is told to trust them). A result folder
written by ``armbench run`` is read through its ``timeseries.parquet``; ``position="q_meas"``
takes the encoder readings the controller saw instead of the true ``q``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from armbench.util.errors import ValidationError

__all__ = ["Log"]


def _matrix(a: np.ndarray | None, K: int, name: str, n: int | None = None) -> np.ndarray | None:
    if a is None:
        return None
    m = np.asarray(a, dtype=float)
    if m.ndim == 1:
        m = m[:, None]
    if m.ndim != 2 or m.shape[0] != K or (n is not None and m.shape[1] != n):
        want = f"({K}, {n})" if n is not None else f"({K}, n)"
        raise ValidationError(name, f"must have shape {want} (one row per time), got {m.shape}")
    if not np.all(np.isfinite(m)):
        bad = int(np.argwhere(~np.isfinite(m))[0, 0])
        raise ValidationError(name, f"must be finite (row {bad} is not)")
    m.setflags(write=False)
    return m


@dataclass(frozen=True)
class Log:
    """``t`` (K,), ``q`` and ``tau`` (K, n); ``qd``, ``qdd`` (K, n) or None."""

    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    source: str = ""

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ValidationError("t", f"must be a 1-D array of at least 2 times, got {t.shape}")
        if not np.all(np.isfinite(t)):
            raise ValidationError("t", "must be finite")
        if not np.all(np.diff(t) > 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise ValidationError("t", f"must increase strictly (rows {k} and {k + 1} do not)")
        t.setflags(write=False)
        object.__setattr__(self, "t", t)
        K = t.size
        q = _matrix(self.q, K, "q")
        assert q is not None
        n = q.shape[1]
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "tau", _matrix(self.tau, K, "tau", n))
        object.__setattr__(self, "qd", _matrix(self.qd, K, "qd", n))
        object.__setattr__(self, "qdd", _matrix(self.qdd, K, "qdd", n))

    @property
    def n(self) -> int:
        return int(self.q.shape[1])

    def __len__(self) -> int:
        return int(self.t.size)

    @property
    def sample_time(self) -> float:
        """The sample period [s]; the fit's zero-phase filter needs it uniform."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    def check_uniform(self, rtol: float = 1e-6) -> float:
        """The sample period, or a ValidationError naming the first irregular step."""
        h = self.sample_time
        dev = np.abs(np.diff(self.t) - h)
        if dev.max() > rtol * h + 1e-12:
            k = int(np.argmax(dev))
            raise ValidationError(
                "t",
                f"must be uniformly sampled (step {k}: {self.t[k + 1] - self.t[k]:.6g} s, "
                f"mean {h:.6g} s); resample the log first",
            )
        return h

    @classmethod
    def read(cls, path: str | os.PathLike[str], *, position: str = "q") -> Log:
        """A Parquet (``.parquet``) or CSV (``.csv``) table, or a result folder (its
        ``timeseries.parquet``). ``position``: the column prefix of the joint positions
        (``q``, or ``q_meas`` for a simulated run's encoder readings)."""
        p = Path(path)
        if p.is_dir():
            p = p / "timeseries.parquet"
        if not p.is_file():
            raise ValidationError(
                str(p), "no such file (a .parquet or .csv log, or a result folder)"
            )
        suffix = p.suffix.lower()
        try:
            if suffix == ".parquet":
                import pyarrow.parquet as pq

                table = pq.read_table(p)
            elif suffix == ".csv":
                import pyarrow.csv as pc

                table = pc.read_csv(p)
            else:
                raise ValidationError(
                    str(p), f"unknown log format {suffix!r}; allowed: .parquet, .csv"
                )
        except ValidationError:
            raise
        except Exception as e:  # pyarrow's own errors: not a table at all
            raise ValidationError(
                str(p), f"not a readable table ({type(e).__name__}: {e})"
            ) from None
        names = set(table.column_names)
        n = 0
        while f"{position}_{n}" in names:
            n += 1
        need = [
            "t",
            *(f"{position}_{j}" for j in range(max(n, 1))),
            *(f"tau_{j}" for j in range(max(n, 1))),
        ]
        missing = [c for c in need if c not in names]
        if missing:
            raise ValidationError(
                str(p),
                f"missing columns {', '.join(missing[:6])} (a log has t, {position}_0.., "
                f"tau_0..; it has {', '.join(table.column_names[:8])})",
            )

        def col(c: str) -> np.ndarray:
            a = table.column(c).to_numpy(zero_copy_only=False)
            if a.dtype.kind not in "fiu":
                raise ValidationError(
                    str(p), f"column {c} must be numeric, got {table.column(c).type}"
                )
            return a.astype(float)

        def stack(prefix: str) -> np.ndarray | None:
            if not all(f"{prefix}_{j}" in names for j in range(n)):
                return None
            return np.column_stack([col(f"{prefix}_{j}") for j in range(n)])

        try:
            return cls(
                t=col("t"),
                q=stack(position),
                tau=stack("tau"),
                qd=stack("qd"),
                qdd=stack("qdd"),
                source=str(p),
            )
        except ValidationError as e:
            raise ValidationError(f"{p}: {e.field}", str(e)[len(e.field) + 2 :]) from None

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the log as Parquet (``.parquet``) or CSV (``.csv``), atomically."""
        import pyarrow as pa

        from armbench.util.atomic import atomic_write

        p = Path(path)
        cols: dict[str, np.ndarray] = {"t": self.t}
        for prefix in ("q", "tau", "qd", "qdd"):
            a = getattr(self, prefix)
            if a is not None:
                cols.update({f"{prefix}_{j}": a[:, j] for j in range(self.n)})
        table = pa.table(cols)
        if p.suffix.lower() == ".csv":
            import pyarrow.csv as pc

            return atomic_write(p, lambda tmp: pc.write_csv(table, tmp))
        if p.suffix.lower() != ".parquet":
            raise ValidationError(str(p), "a log is written as .parquet or .csv")
        import pyarrow.parquet as pq

        return atomic_write(p, lambda tmp: pq.write_table(table, tmp))
