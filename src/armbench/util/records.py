"""Named-field helpers for the numpy structured arrays the simulator's kernels read."""

from __future__ import annotations

import numpy as np

__all__ = ["field_names"]


def field_names(dtype: np.dtype) -> tuple[str, ...]:
    """The field names of a structured dtype (an error for a plain one, never None)."""
    names = dtype.names
    if names is None:
        raise TypeError(f"{dtype} is not a structured dtype")
    return names
