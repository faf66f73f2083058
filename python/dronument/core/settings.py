# SPDX-License-Identifier: BSD-3-Clause
"""Settings as data: frozen dataclasses built from (nested) mappings, with unknown keys an error
naming them, and copied field by field into the C++ params structs they mirror."""

from __future__ import annotations

from dataclasses import dataclass, fields, is_dataclass
from typing import Any


@dataclass(frozen=True)
class Mount:
    """Where a sensor sits on the body: position (m) and roll, pitch, yaw (rad), in the body
    frame."""

    p_body_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)


def plain(value: Any) -> Any:
    """Tuples become lists (YAML and JSON have no tuples)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def build_settings(cls: type, values: dict[str, Any], where: str) -> Any:
    """A settings dataclass from a (nested) mapping; unknown keys are errors naming them."""
    if not isinstance(values, dict):
        raise ValueError(f"section '{where}' must be a mapping of settings")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"unknown setting(s) {unknown} in '{where}'; known: {sorted(known)}")
    out = {}
    for key, value in values.items():
        default = getattr(cls(), key)
        if is_dataclass(default):
            out[key] = build_settings(type(default), value, f"{where}.{key}")
        elif isinstance(default, tuple) and isinstance(value, list):
            out[key] = tuple(value)
        else:
            out[key] = value
    return cls(**out)


def to_native(settings: Any, native: Any, where: str = "") -> Any:
    """Copy a settings dataclass into the C++ params struct `native` (a bound instance holding
    its defaults), field by field and recursively; returns `native`. A field the struct lacks, or
    a value it cannot take, is a ValueError naming the setting. Fields marked
    ``field(metadata={"native": False})`` stay on the Python side."""
    where = where or type(settings).__name__
    for f in fields(settings):
        if f.metadata.get("native") is False:
            continue
        name = f"{where}.{f.name}"
        value = getattr(settings, f.name)
        if not hasattr(native, f.name):
            raise ValueError(f"setting '{name}' has no counterpart in {type(native).__name__}")
        current = getattr(native, f.name)
        if is_dataclass(value):
            setattr(native, f.name, to_native(value, current, name))
            continue
        if hasattr(type(current), "__members__"):  # a bound C++ enum, set by its name
            members = type(current).__members__
            if value not in members:
                raise ValueError(
                    f"unknown value {value!r} for setting '{name}'; choose one of {sorted(members)}"
                )
            value = members[value]
        try:
            setattr(native, f.name, value)
        except (TypeError, OverflowError) as error:
            raise ValueError(f"setting '{name}' cannot be {value!r}: {error}") from None
    return native


def native_fields(native: Any) -> dict[str, Any]:
    """The fields of a bound C++ params struct as a nested dict of plain values (enums by name,
    vectors as tuples), for comparing defaults with the Python side."""
    out: dict[str, Any] = {}
    for name in dir(native):
        if name.startswith("_"):
            continue
        value = getattr(native, name)
        if callable(value):
            continue
        if hasattr(type(value), "__members__"):
            out[name] = value.name
        elif hasattr(value, "__dict__") or type(value).__module__.endswith("_core"):
            out[name] = native_fields(value)
        elif hasattr(value, "shape"):
            out[name] = tuple(float(v) for v in value.ravel())
        else:
            out[name] = value
    return out
