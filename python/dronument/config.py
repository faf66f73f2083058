# SPDX-License-Identifier: BSD-3-Clause
"""Settings as data: every settings dataclass of the package in one YAML (or JSON) document,
with the defaults printed by ``dronument config`` and files loaded back section by section."""

from __future__ import annotations

import json
from dataclasses import asdict, is_dataclass
from pathlib import Path
from typing import Any, Union

from dronument.core.settings import build_settings, plain

PathLike = Union[str, Path]


def _sections() -> dict[str, type]:
    from dronument.localization.settings import LocalizerSettings, PipelineSettings, TargetSettings
    from dronument.map.prepare import PrepareParams
    from dronument.sim.flight import SensorConfig
    from dronument.sim.survey import TlsScanner
    from dronument.sim.world import ChurchParams

    return {
        "church": ChurchParams,
        "tls_scanner": TlsScanner,
        "prepare": PrepareParams,
        "sensors": SensorConfig,
        "localizer": LocalizerSettings,
        "target": TargetSettings,
        "pipeline": PipelineSettings,
    }


def defaults() -> dict[str, dict[str, Any]]:
    """The default settings of every section."""
    return {name: plain(asdict(cls())) for name, cls in _sections().items()}


def dump(settings: dict[str, Any], fmt: str = "yaml") -> str:
    if fmt == "json":
        return json.dumps(plain(settings), indent=2)
    if fmt != "yaml":
        raise ValueError(f"unknown format {fmt!r}: use 'yaml' or 'json'")
    import yaml

    return yaml.safe_dump(plain(settings), sort_keys=False)


def load(path: PathLike) -> dict[str, Any]:
    """A settings file (YAML or JSON, by content) as section objects; missing sections and
    missing keys keep their defaults; an unknown section or key is an error naming it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no settings file at '{path}'")
    import yaml

    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as error:
        raise ValueError(f"'{path}' is not valid YAML or JSON: {error}") from None
    if not isinstance(data, dict):
        raise ValueError(f"'{path}' must hold a mapping of sections ({', '.join(_sections())})")
    sections = _sections()
    unknown = sorted(set(data) - set(sections))
    if unknown:
        raise ValueError(f"unknown section(s) {unknown} in '{path}'; sections: {sorted(sections)}")
    return {name: build_settings(cls, data.get(name, {}), name) for name, cls in sections.items()}


def with_overrides(
    overrides: dict[str, Any], base: Union[dict[str, Any], None] = None
) -> dict[str, Any]:
    """Section objects from dotted overrides ("localizer.mcl.min_particles": 500, ...) on top of
    `base` (a mapping of section name -> settings object or dict; defaults when None)."""
    sections = _sections()
    merged: dict[str, dict[str, Any]] = {}
    for name, cls in sections.items():
        value = (base or {}).get(name)
        merged[name] = plain(asdict(value)) if is_dataclass(value) else dict(value or {})
    for dotted, value in overrides.items():
        parts = dotted.split(".")
        if len(parts) < 2 or parts[0] not in sections:
            raise ValueError(
                f"setting '{dotted}' must be 'section.key[.key]' with a section of "
                f"{sorted(sections)}"
            )
        node = merged[parts[0]]
        for part in parts[1:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"setting '{dotted}': '{part}' is a value, not a section")
        node[parts[-1]] = plain(value)
    return {name: build_settings(cls, merged[name], name) for name, cls in sections.items()}
