# SPDX-License-Identifier: BSD-3-Clause
"""LAS and LAZ clouds through laspy (LAZ through its lazrs backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dronument.io.cloud import Cloud


def read(path: Path) -> Cloud:
    try:
        import laspy
    except ImportError as error:  # pragma: no cover - laspy is a dependency
        raise ImportError("reading LAS/LAZ needs laspy: pip install 'laspy[lazrs]'") from error
    try:
        las = laspy.read(str(path))
    except Exception as error:
        raise ValueError(f"'{path}' is not a readable LAS/LAZ file: {error}") from None
    points = np.stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)], axis=1).astype(
        np.float64
    )
    names = set(las.point_format.dimension_names)
    intensity = np.asarray(las.intensity, np.float32) if "intensity" in names else None
    colour = None
    if {"red", "green", "blue"} <= names:
        rgb = np.stack([np.asarray(las.red), np.asarray(las.green), np.asarray(las.blue)], axis=1)
        colour = (rgb >> 8).astype(np.uint8) if rgb.max(initial=0) > 255 else rgb.astype(np.uint8)
    return Cloud(points=points, intensity=intensity, colour=colour, source=str(path))
