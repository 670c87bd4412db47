"""Conversion of user input to the C-contiguous float64 arrays the native layer takes."""

from __future__ import annotations

import numpy as np

from .errors import ArgumentError


def as_f64(x, name: str) -> np.ndarray:
    """Any real array-like to a contiguous float64 array; anything else is an error."""
    try:
        arr = np.asarray(x)
    except Exception as exc:  # ragged lists and the like
        raise ArgumentError(f"argument `{name}`: not an array of numbers ({exc})") from None
    if arr.dtype == np.bool_ or not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise ArgumentError(
            f"argument `{name}`: expected real numbers (a float or integer dtype), got dtype {arr.dtype}"
        )
    return np.ascontiguousarray(arr, dtype=np.float64)
