# SPDX-License-Identifier: BSD-3-Clause
"""Output records of the C++ core arrive as columns (one NumPy array per quantity, built by the
bindings' Columns helper); :func:`from_columns` makes them a dataclass of arrays."""

from __future__ import annotations

from dataclasses import fields
from typing import Any, TypeVar

import numpy as np

T = TypeVar("T")


def from_columns(cls: type[T], columns: dict[str, Any]) -> T:
    """A dataclass whose fields take the columns of their names; columns without a field go to
    its `extra` dict when it has one, and are an error otherwise."""
    names = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    values = {k: np.asarray(v) for k, v in columns.items() if k in names}
    rest = {k: np.asarray(v) for k, v in columns.items() if k not in names}
    if "extra" in names:
        values["extra"] = rest
    elif rest:
        raise ValueError(f"{cls.__name__} has no field for the column(s) {sorted(rest)}")
    missing = sorted(names - set(values) - {"extra"})
    if missing:
        raise ValueError(f"{cls.__name__}: the core returned no column {missing}")
    return cls(**values)
