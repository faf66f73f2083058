# SPDX-License-Identifier: BSD-3-Clause
"""Checks at the NumPy boundary: shapes, dtypes and finiteness, with messages naming the
argument."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def is_numeric(array: np.ndarray) -> bool:
    """Whether an array holds real numbers (floats or integers; not objects, strings, booleans
    or complex numbers)."""
    return np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)


def points(value: Any, name: str, *, allow_single: bool = False) -> FloatArray:
    """Return `value` as a C-contiguous float64 N x 3 array, or raise ValueError.

    With `allow_single`, a single point of shape (3,) becomes a 1 x 3 array.
    """
    array = np.asarray(value)
    if not is_numeric(array):
        raise ValueError(f"{name} must be a numeric array, got dtype {array.dtype}")
    if allow_single and array.shape == (3,):
        array = array.reshape(1, 3)
    if array.ndim != 2 or array.shape[1] != 3:
        expected = "(3,) or (N, 3)" if allow_single else "(N, 3)"
        raise ValueError(f"{name} must have shape {expected}, got {array.shape}")
    if array.shape[0] == 0:
        raise ValueError(f"{name} is empty: pass at least one row")
    array = np.ascontiguousarray(array, dtype=np.float64)
    if not np.isfinite(array).all():
        row = int(np.argwhere(~np.isfinite(array))[0][0])
        raise ValueError(f"{name} has a non-finite value (NaN or inf) in row {row}")
    return array


def positive(value: float, name: str) -> float:
    """Return `value` as a float if it is finite and > 0, else raise ValueError."""
    number = float(value)
    if not np.isfinite(number) or number <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return number


def vector(value: Any, name: str, size: int) -> FloatArray:
    """Return `value` as a float64 array of `size` finite numbers, or raise ValueError."""
    array = np.asarray(value)
    if not is_numeric(array):
        raise ValueError(f"{name} must be numbers, got dtype {array.dtype}")
    if array.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {array.shape}")
    array = array.astype(np.float64)
    if not np.isfinite(array).all():
        raise ValueError(f"{name} has a non-finite value (NaN or inf): {array.tolist()}")
    return array


def number(value: Any, name: str) -> float:
    """Return `value` as a float (NaN and inf allowed, the callee decides), or raise ValueError
    for what is not a real number."""
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise ValueError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    if isinstance(value, (complex, np.complexfloating)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    return float(value)


def count(value: Any, name: str) -> int:
    """Return `value` as an int if it is a whole number, or raise ValueError."""
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        if not (isinstance(value, (float, np.floating)) and float(value).is_integer()):
            raise ValueError(f"{name} must be a whole number, got {value!r}")
    number_ = int(value)
    if abs(number_) > 2**31 - 1:
        raise ValueError(f"{name} is out of range: {value!r}")
    return number_
