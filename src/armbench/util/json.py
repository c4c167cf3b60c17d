"""JSON-safe plain data: the one sanitiser that every JSON writer of armbench uses."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["dumps", "plain"]


def plain(x: Any, *, keep_nonfinite: bool = False) -> Any:
    """``x`` as plain Python data: mappings to dicts with string keys, lists, tuples and
    arrays to lists, numpy scalars to Python numbers, paths and other objects to strings.

    Non-finite floats become None (JSON has no inf or nan, ``null`` is what every JSON
    reader accepts); ``keep_nonfinite=True`` keeps them, for TOML, which has inf and nan.
    """
    if isinstance(x, Mapping):
        return {str(k): plain(v, keep_nonfinite=keep_nonfinite) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [plain(v, keep_nonfinite=keep_nonfinite) for v in x]
    if isinstance(x, np.ndarray):
        return plain(x.tolist(), keep_nonfinite=keep_nonfinite)
    if isinstance(x, np.generic):
        return plain(x.item(), keep_nonfinite=keep_nonfinite)
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, int):
        return int(x)
    if isinstance(x, float):
        return float(x) if keep_nonfinite or math.isfinite(x) else None
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    return str(x)


def dumps(obj: Any, **kwargs: Any) -> str:
    """``json.dumps(plain(obj))``: strict JSON (no NaN or Infinity tokens)."""
    return json.dumps(plain(obj), allow_nan=False, **kwargs)
