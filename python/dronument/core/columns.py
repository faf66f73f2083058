# SPDX-License-Identifier: BSD-3-Clause
"""Output records of the C++ core arrive as columns (one NumPy array per quantity, built by the
bindings' Columns helper); :func:`from_columns` makes them a dataclass of arrays, and
:func:`concatenate` joins such records of consecutive stretches of a flight."""

from __future__ import annotations

from dataclasses import fields
from typing import Any, Sequence, TypeVar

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


def concatenate(cls: type[T], parts: Sequence[T]) -> T:
    """One record of `cls` holding the rows of `parts` in order (the records of consecutive
    stretches of a flight, say); every field is joined along its first axis, and so is every
    column of an `extra` dict."""
    if not parts:
        raise ValueError(f"concatenate: no {cls.__name__} records to join")
    values: dict[str, Any] = {}
    for f in fields(cls):  # type: ignore[arg-type]
        columns = [getattr(p, f.name) for p in parts]
        if f.name == "extra":
            keys = set(columns[0])
            if any(set(c) != keys for c in columns):
                raise ValueError(f"concatenate: the {cls.__name__} records differ in their extras")
            values["extra"] = {k: np.concatenate([c[k] for c in columns]) for k in columns[0]}
        else:
            values[f.name] = np.concatenate(columns)
    return cls(**values)
