# SPDX-License-Identifier: BSD-3-Clause
"""Integer enums that mirror the C++ ones, with the bindings' lower-case names."""

from __future__ import annotations

import enum
from typing import Any, TypeVar

E = TypeVar("E", bound="LabelledEnum")


class LabelledEnum(enum.IntEnum):
    """An IntEnum whose ``label`` is the C++ binding's lower-case name."""

    @property
    def label(self) -> str:
        return self.name.lower()

    @classmethod
    def labels(cls) -> list[str]:
        return [m.label for m in cls]

    @classmethod
    def parse(cls: type[E], value: Any) -> E:
        """The member given as itself or as its label; ValueError naming the choices otherwise."""
        if isinstance(value, cls):
            return value
        names = {m.label: m for m in cls}
        if isinstance(value, str) and value in names:
            return names[value]
        raise ValueError(f"unknown {cls.__name__} {value!r}; one of {sorted(names)}")
