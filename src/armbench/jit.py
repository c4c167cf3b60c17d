"""Optional compilation of armbench's per-sample kernels with numba.

``njit`` compiles a function (cached on disk, numpy's error model: a division by zero
gives inf/nan, which the loop's checks then report, instead of raising inside the kernel);
without numba it returns the function unchanged, so everything still runs, slower.
"""

from __future__ import annotations

from collections.abc import Callable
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
