"""Optional compilation of armbench's per-sample kernels with numba.

``njit`` compiles a function (cached on disk, numpy's error model: a division by zero
gives inf/nan, which the loop's checks then report, instead of raising inside the kernel);
without numba it returns the function unchanged, so everything still runs, slower.

numba compiles a kernel the first time it is called and caches the machine code beside
the source (or in ``NUMBA_CACHE_DIR``), so only what a run uses is compiled, once per
installation; :func:`compile_notices` tells the user when that happens.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

try:
    import numba

    HAVE_NUMBA = True
    njit: Callable[[Any], Any] = numba.njit(cache=True, error_model="numpy")
except ImportError:  # pragma: no cover - exercised only where numba is absent
    HAVE_NUMBA = False

    def njit(f: Any) -> Any:
        return f


try:
    import numba as _nb

    def vectorize(f: Any) -> Any:
        """``f`` of float scalars as a float64 ufunc: callable with scalars or arrays from
        Python and from compiled code (numba.vectorize, cached); np.vectorize without numba."""
        nargs = f.__code__.co_argcount
        sig = "float64(" + ", ".join(["float64"] * nargs) + ")"
        return _nb.vectorize([sig], cache=True)(f)

except ImportError:  # pragma: no cover
    import numpy as _np

    def vectorize(f: Any) -> Any:
        return _np.vectorize(f, otypes=[float])


@contextmanager
def compile_notices(emit: Callable[[str], None]) -> Iterator[dict[str, Any]]:
    """Say what numba compiles while the block runs, for terminals and logs alike.

    At the first compilation (a cache miss: the first run after installing or updating
    armbench, or a kernel numba cannot take from its cache) ``emit`` gets one line naming
    the kernel; when the block ends after compiling, one more line with the count and the
    time. A run
    whose kernels are all cached emits nothing. Yields a dict that ends up holding
    ``kernels`` (names compiled) and ``seconds`` (wall time from the first compilation to
    the end of the block).
    """
    info: dict[str, Any] = {"kernels": [], "seconds": 0.0}
    if not HAVE_NUMBA:
        yield info
        return
    from numba.core import event

    t0: list[float] = []
    depth = [0]

    class _Listener(event.Listener):
        def on_start(self, ev: Any) -> None:
            depth[0] += 1
            if depth[0] > 1:  # a kernel called by the one being compiled
                return
            disp = ev.data.get("dispatcher")
            fn = getattr(disp, "py_func", None)
            name = f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', '?')}"
            info["kernels"].append(name)
            if not t0:
                t0.append(time.perf_counter())
                emit(
                    f"numba is compiling {name} and the kernels it calls: machine code for "
                    "this run, cached on disk, so the first run after installing waits for it"
                )

        def on_end(self, ev: Any) -> None:
            depth[0] -= 1

    with event.install_listener("numba:compile", _Listener()):
        try:
            yield info
        finally:
            if t0:
                info["seconds"] = time.perf_counter() - t0[0]
                emit(f"compiled {len(info['kernels'])} kernel(s) in {info['seconds']:.1f} s")


def drop_vanished_overloads(dispatcher: Any) -> Any:
    """Keep ``dispatcher``'s on-disk cache index writable when it holds overloads for
    functions passed as arguments that no longer exist.

    A kernel that takes a controller's compiled step as an argument (the loop's whole-run
    path) has one cached overload per step function. numba rebuilds those functions from
    the index and keeps only the most recent ones alive, so once the index names more of
    them than that, saving a new overload fails with "ReferenceError: underlying object has
    vanished". The index is then saved without the vanished entries (they are compiled
    again when used); everything else is numba's own caching.
    """
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is None:  # no numba, or caching off
        return dispatcher
    save = cache_file._save_index

    def _save_index(overloads: dict) -> None:
        try:
            save(overloads)
        except ReferenceError:
            for key in list(overloads):
                try:
                    cache_file._dump(key)
                except ReferenceError:
                    del overloads[key]
            save(overloads)

    cache_file._save_index = _save_index
    return dispatcher
