# SPDX-License-Identifier: BSD-3-Clause
"""ASTM E57 surveys (Leica, FARO exports) through pye57: every scan placed by its pose."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dronument.io.cloud import Cloud


def read(path: Path) -> Cloud:
    try:
        import pye57
    except ImportError as error:  # pragma: no cover - pye57 is a dependency
        raise ImportError("reading E57 needs pye57: pip install pye57") from error
    try:
        e57 = pye57.E57(str(path))
    except Exception as error:  # libE57 raises its own exception types
        raise ValueError(f"'{path}' is not a readable E57 file: {error}") from None
    clouds = []
    for i in range(e57.scan_count):
        try:
            data = e57.read_scan(
                i, intensity=True, colors=True, ignore_missing_fields=True, transform=True
            )
        except Exception as error:
            raise ValueError(f"'{path}': scan {i} cannot be read: {error}") from None
        points = np.stack(
            [data["cartesianX"], data["cartesianY"], data["cartesianZ"]], axis=1
        ).astype(np.float64)
        valid = np.ones(len(points), bool)
        if "cartesianInvalidState" in data:
            valid &= np.asarray(data["cartesianInvalidState"]) == 0
        intensity = np.asarray(data["intensity"], np.float32) if "intensity" in data else None
        colour = None
        if all(k in data for k in ("colorRed", "colorGreen", "colorBlue")):
            colour = np.stack(
                [data["colorRed"], data["colorGreen"], data["colorBlue"]], axis=1
            ).astype(np.uint8)
        origin = np.asarray(e57.get_header(i).translation, np.float64).reshape(1, 3)
        cloud = Cloud(
            points=points,
            intensity=intensity,
            colour=colour,
            station=np.zeros(len(points), np.int32),
            station_origins_m=origin,
            source=f"{path}#scan{i}",
        )
        clouds.append(cloud.select(valid))
    if not clouds:
        raise ValueError(f"'{path}' holds no scans")
    return Cloud.concatenate(clouds)
