"""A Mamdani system tabulated on a regular grid: the fast path of a fuzzy controller.

Embedded fuzzy controllers evaluate a precomputed control surface instead of running the
inference every sample; :class:`ControlSurface` is that table with multilinear
interpolation, :func:`interpolate` the same lookup compiled (numba) for the controller's
step, and :func:`cached_surface` tabulates a system once per machine (a 41^3 table is
68921 exact inferences, about a second) and keeps it in memory and on disk.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armbench.util.errors import ValidationError
from armbench.util.jit import njit

__all__ = ["ControlSurface", "cached_surface", "interpolate"]


@njit
def interpolate(values, lo, step, G, k, x, out, frac):  # pragma: no cover - numba
    """Multilinear lookup for every joint j: ``out[j]`` = the table ``values[j]`` (G^k
    nodes, C order, node spacing ``step[j, d]`` from ``lo[j, d]``) at ``x[j, :k]``, the
    inputs clipped to the grid; ``frac`` (k,) is scratch (the kernel allocates nothing).
    The same arithmetic as :meth:`ControlSurface.__call__` up to the order of the corner
    sums (corners in binary order, dimension 0 first)."""
    nj = values.shape[0]
    for j in range(nj):
        base = 0
        stride = 1
        for d in range(k - 1, -1, -1):
            s = (x[j, d] - lo[j, d]) / step[j, d]
            if s < 0.0:
                s = 0.0
            elif s > G - 1:
                s = G - 1.0
            i = int(s)
            if i >= G - 1:
                i = G - 2
            base += i * stride
            frac[d] = s - i
            stride *= G
        acc = 0.0
        for c in range(1 << k):
            w = 1.0
            for d in range(k):
                w *= frac[d] if (c >> (k - 1 - d)) & 1 else 1.0 - frac[d]
            off = base
            stride = 1
            for d in range(k - 1, -1, -1):
                if (c >> (k - 1 - d)) & 1:
                    off += stride
                stride *= G
            acc += w * values[j, off]
        out[j] = acc


class ControlSurface:
    """A system tabulated on a regular grid, evaluated by multilinear interpolation.

    ``__call__`` is pure Python (a few microseconds for 3 inputs); ``batch`` is vectorized.
    Inputs are clipped to the grid, as the exact system clips them to the universes.
    """

    def __init__(self, system: Any, grids: Sequence[np.ndarray], values: np.ndarray) -> None:
        self.system = system
        self.grids = tuple(np.asarray(g, dtype=float) for g in grids)
        self.values = np.ascontiguousarray(values, dtype=float)
        for d, g in enumerate(self.grids):
            step = np.diff(g) if g.ndim == 1 and g.size >= 2 else np.zeros(1)
            if not (step > 0).all() or np.ptp(step) > 1e-9 * step.mean():
                raise ValidationError(
                    f"grids[{d}]", "must be evenly spaced, increasing, >= 2 points"
                )
        if self.values.shape != tuple(g.size for g in self.grids):
            raise ValidationError(
                "values",
                f"shape {self.values.shape} does not match the grids "
                f"{tuple(g.size for g in self.grids)}",
            )
        self._n = len(self.grids)
        self._lo = [float(g[0]) for g in self.grids]
        self._hi = [float(g[-1]) for g in self.grids]
        self._cells = [g.size - 1 for g in self.grids]
        self._inv = [
            c / (hi - lo) for c, lo, hi in zip(self._cells, self._lo, self._hi, strict=True)
        ]
        self._strides = [s // 8 for s in self.values.strides]
        self._flat = self.values.ravel().tolist()
        self._corners = [
            [(c >> (self._n - 1 - d)) & 1 for d in range(self._n)] for c in range(2**self._n)
        ]

    def _locate(self, d: int, v: float) -> tuple[int, float]:
        if v != v:
            raise ValidationError(f"x[{d}]", "is NaN")
        t = (v - self._lo[d]) * self._inv[d]
        n = self._cells[d]
        if t <= 0.0:
            return 0, 0.0
        if t >= n:
            return n - 1, 1.0
        i = int(t)
        return i, t - i

    def __call__(self, x: ArrayLike) -> float:
        if len(x) != self._n:  # type: ignore[arg-type]
            raise ValidationError("x", f"needs {self._n} values, got {len(x)}")  # type: ignore[arg-type]
        v = self._flat
        if self._n == 3:
            i0, f0 = self._locate(0, float(x[0]))  # type: ignore[index]
            i1, f1 = self._locate(1, float(x[1]))  # type: ignore[index]
            i2, f2 = self._locate(2, float(x[2]))  # type: ignore[index]
            s0, s1, _ = self._strides
            b = i0 * s0 + i1 * s1 + i2
            c00 = v[b] + f2 * (v[b + 1] - v[b])
            c01 = v[b + s1] + f2 * (v[b + s1 + 1] - v[b + s1])
            b += s0
            c10 = v[b] + f2 * (v[b + 1] - v[b])
            c11 = v[b + s1] + f2 * (v[b + s1 + 1] - v[b + s1])
            c0 = c00 + f1 * (c01 - c00)
            c1 = c10 + f1 * (c11 - c10)
            return c0 + f0 * (c1 - c0)
        loc = [self._locate(d, float(x[d])) for d in range(self._n)]  # type: ignore[index]
        base = sum(i * s for (i, _), s in zip(loc, self._strides, strict=True))
        total = 0.0
        for corner in self._corners:
            w, off = 1.0, base
            for d, bit in enumerate(corner):
                f = loc[d][1]
                w *= f if bit else 1.0 - f
                off += bit * self._strides[d]
            total += w * v[off]
        return total

    def batch(self, X: ArrayLike) -> NDArray[np.float64]:
        """Vectorized multilinear interpolation for the rows of X (shape (B, n))."""
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self._n:
            raise ValidationError("X", f"must have shape (B, {self._n}), got {X.shape}")
        if np.isnan(X).any():
            raise ValidationError("X", "contains NaN")
        idx, frac = [], []
        for d in range(self._n):
            t = np.clip((X[:, d] - self._lo[d]) * self._inv[d], 0.0, self._cells[d])
            i = np.minimum(t.astype(np.intp), self._cells[d] - 1)
            idx.append(i)
            frac.append(t - i)
        out = np.zeros(X.shape[0])
        for corner in self._corners:
            w = np.ones(X.shape[0])
            sub = []
            for d, bit in enumerate(corner):
                w = w * (frac[d] if bit else 1.0 - frac[d])
                sub.append(idx[d] + bit)
            out += w * self.values[tuple(sub)]
        return out

    def max_error(self, samples: int = 20000, seed: int = 0) -> float:
        """Largest |surface - exact inference| over ``samples`` uniform random inputs."""
        if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 1:
            raise ValidationError("samples", f"must be a positive int, got {samples!r}")
        rng = np.random.default_rng(seed)
        X = rng.uniform(self._lo, self._hi, size=(int(samples), self._n))
        return float(np.max(np.abs(self.batch(X) - self.system.evaluate_batch(X))))


_MEMORY: dict[tuple[Any, int], ControlSurface] = {}


def _cache_dir() -> Path:
    return Path(os.environ.get("ARMBENCH_CACHE", Path.home() / ".cache" / "armbench"))


def cached_surface(system: Any, grid: int = 41) -> ControlSurface:
    """``system.surface(grid)``, computed once per process and once per machine.

    The disk key fingerprints the system by its whole definition (``system.key``: variables,
    rules, operators, resolution) and by its exact output at fixed probe points, so a changed
    rule base, membership function or engine never reuses a stale table. A cache that cannot
    be written (read-only home) only costs the recomputation. ``ARMBENCH_CACHE`` moves the
    folder (default ``~/.cache/armbench``).
    """
    if isinstance(grid, bool) or not isinstance(grid, int | np.integer) or grid < 2:
        raise ValidationError("grid", f"must be an integer >= 2, got {grid!r}")
    grid = int(grid)
    mem = (system.key, grid)
    hit = _MEMORY.get(mem)
    if hit is not None:
        return hit
    from armbench.util.atomic import atomic_write

    lo = np.array([v.universe[0] for v in system.inputs])
    hi = np.array([v.universe[1] for v in system.inputs])
    probe = lo + (hi - lo) * np.random.default_rng(12345).random((32, lo.size))
    h = hashlib.sha256()
    h.update(repr((grid, system.key)).encode())
    h.update(np.round(system.evaluate_batch(probe), 12).tobytes())
    path = _cache_dir() / f"fuzzy-surface-{h.hexdigest()[:24]}.npy"
    grids = [np.linspace(a, b, grid) for a, b in zip(lo, hi, strict=True)]
    surf = None
    try:
        values = np.load(path)
        if values.shape == (grid,) * lo.size:
            surf = ControlSurface(system, grids, values)
    except (OSError, ValueError):
        pass
    if surf is None:
        surf = system.surface(grid)
        try:
            atomic_write(path, lambda tmp: np.save(open(tmp, "wb"), surf.values))
        except OSError:  # a read-only home is no reason to fail
            pass
    _MEMORY[mem] = surf
    return surf
