"""Optional compilation of armbench's per-sample kernels with numba.

``njit`` compiles a function (cached on disk, numpy's error model: a division by zero
gives inf/nan, which the loop's checks then report, instead of raising inside the kernel);
without numba it returns the function unchanged, so everything still runs, slower.

numba compiles a kernel the first time it is called and caches the machine code beside
the source (or in ``NUMBA_CACHE_DIR``), so only what a run uses is compiled, once per
installation; :func:`compile_notices` tells the user when that happens.
"""

from __future__ import annotations

import hashlib
import os
import re
import time
import types
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from armbench.util.stamp import cache_base, source_stamp

try:
    import numba
    from numba.core.caching import (
        CompileResultCacheImpl,
        FunctionCache,
        _CacheLocator,
        _SourceFileBackedLocatorMixin,
    )

    HAVE_NUMBA = True
    # The plant's joint records (sim.plant.JOINT) and the loop's extend the chain records
    # (model.chain.CHAIN) with the same leading fields at the same offsets, by design, so a
    # chain kernel compiled for one serves the others: numba's record subtyping, which it
    # announces as experimental each time. The layouts are built from CHAIN.descr.
    warnings.filterwarnings(
        "ignore",
        message=r"Record\(.*has been considered a subtype",
        category=numba.NumbaExperimentalFeatureWarning,
    )
except ImportError:  # pragma: no cover - exercised only where numba is absent
    HAVE_NUMBA = False


def cache_root() -> str:
    """Where armbench's compiled kernels are cached: ``$NUMBA_CACHE_DIR`` (or
    :func:`armbench.util.stamp.cache_base` / ``numba``) / the stamp of every armbench source
    file (:func:`armbench.util.stamp.source_stamp`).

    numba checks a cached kernel against its own source file only, not against the kernels
    it calls in other modules, so an edited plant or sensor kernel would leave the loop's
    cached machine code stale; keying the whole cache on all of armbench's sources makes any
    change (an edit, an upgrade) start a fresh cache instead.
    """
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(cache_base(), "numba")
    return os.path.join(base, source_stamp())


if HAVE_NUMBA:

    class _Locator(_SourceFileBackedLocatorMixin, _CacheLocator):
        """Caches a kernel under :func:`cache_root`, beside its source file's stamp."""

        def __init__(self, py_func: Any, py_file: str):
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            sub = self.get_suitable_cache_subpath(py_file)
            self._cache_path = os.path.join(cache_root(), sub)

        def get_cache_path(self) -> str:
            return self._cache_path

    class _Impl(CompileResultCacheImpl):
        _locator_classes = [_Locator]

    class _Cache(FunctionCache):
        _impl_class = _Impl

    def njit(f: Any) -> Any:
        """``f`` compiled by numba (numpy's error model), cached under :func:`cache_root`."""
        disp = numba.njit(error_model="numpy")(f)
        try:
            disp._cache = _Cache(disp.py_func)  # type: ignore[attr-defined]  # numba internal
        except RuntimeError:  # no source file (an interactive definition): not cached
            pass
        return disp

else:  # pragma: no cover

    def njit(f: Any) -> Any:
        return f


def stamp(fn: Any) -> str:
    """What identifies a compiled function's code: its module and name, its bytecode and
    constants, and its source file's size and time (so an edited function is compiled anew)."""
    py = getattr(fn, "py_func", fn)
    code = py.__code__
    h = hashlib.sha1(f"{py.__module__}.{py.__qualname__}".encode())
    h.update(code.co_code)
    h.update(repr(code.co_consts).encode())
    try:
        st = os.stat(code.co_filename)
        h.update(f"{st.st_size}:{st.st_mtime_ns}".encode())
    except OSError:
        pass
    return h.hexdigest()[:16]


_BOUND: dict[Any, Any] = {}


def bind(template: Callable[..., Any], **functions: Any) -> Any:
    """``template`` compiled with the compiled ``functions`` bound as globals of its code:
    how a kernel calls kernels chosen at run time (a wrapper's inner law, the loop's
    controller step) with no function argument, one machine code per combination.

    A compiled function passed as an argument would key numba's cache on the function
    object, so no process could reuse another's machine code; a bound global is a constant
    the compiler sees. The copy is cached on disk under a name that carries the template's
    and every bound function's :func:`stamp`, so an edit to any of them compiles anew
    (numba names cache files by qualified name). Calls with the same template and
    functions return the same dispatcher."""
    key = (template, tuple(sorted(functions.items(), key=lambda kv: kv[0])))
    done = _BOUND.get(key)
    if done is not None:
        return done
    py = getattr(template, "py_func", template)
    glob = dict(py.__globals__)
    glob.update(functions)
    h = hashlib.sha1(stamp(py).encode())
    for name, fn in key[1]:
        h.update(f"{name}={stamp(fn)};".encode())
    f = types.FunctionType(py.__code__, glob, py.__name__, py.__defaults__, py.__closure__)
    # readable and bounded (numba names its cache files after it): the bound functions'
    # module and name, then the stamp of the whole combination
    parts = "_".join(
        re.sub(
            r"\W",
            "_",
            f"{getattr(fn, 'py_func', fn).__module__}_{getattr(fn, 'py_func', fn).__qualname__}",
        )
        for _, fn in key[1]
    )[:80]
    f.__qualname__ = f"{py.__name__}_{parts}_{h.hexdigest()[:16]}"
    f.__module__ = py.__module__
    f.__doc__ = py.__doc__
    done = _BOUND[key] = njit(f)
    return done


try:
    import numba as _nb

    def vectorize(f: Any) -> Any:
        """``f`` of float scalars as a float64 ufunc: callable with scalars or arrays from
        Python and from compiled code (numba.vectorize, cached); np.vectorize without numba."""
        # no signature: a dynamic ufunc compiled at its first call (importing costs
        # nothing; eager signatures made `import armbench.model.terms` load nine ufuncs, ~1 s)
        return _nb.vectorize(cache=True)(f)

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
    time spent compiling. A run whose kernels are all cached emits nothing. Yields a dict
    that ends up holding ``kernels`` (names compiled) and ``seconds`` (wall time inside
    this process's top-level compilations: the cold-start penalty, not the time from the
    first compilation to the end of the block, which holds the run itself; compilations in
    worker processes are theirs).
    """
    info: dict[str, Any] = {"kernels": [], "seconds": 0.0}
    if not HAVE_NUMBA:
        yield info
        return
    from numba.core import event

    started: list[float] = []  # the open top-level compilation's start
    depth = [0]

    class _Listener(event.Listener):
        def on_start(self, ev: Any) -> None:
            depth[0] += 1
            if depth[0] > 1:  # a kernel called by the one being compiled
                return
            disp = ev.data.get("dispatcher")
            fn = getattr(disp, "py_func", None)
            name = f"{getattr(fn, '__module__', '?')}.{getattr(fn, '__qualname__', '?')}"
            if not info["kernels"]:
                emit(
                    f"numba is compiling {name} and the kernels it calls: machine code for "
                    "this run, cached on disk, so the first run after installing waits for it"
                )
            info["kernels"].append(name)
            started[:] = [time.perf_counter()]

        def on_end(self, ev: Any) -> None:
            depth[0] -= 1
            if depth[0] == 0 and started:
                info["seconds"] += time.perf_counter() - started.pop()

    with event.install_listener("numba:compile", _Listener()):
        try:
            yield info
        finally:
            if info["kernels"]:
                emit(f"compiled {len(info['kernels'])} kernel(s) in {info['seconds']:.1f} s")
