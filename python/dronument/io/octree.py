# SPDX-License-Identifier: BSD-3-Clause
"""OctoMap files (``.bt``, ``.ot``): read into the compiled occupancy octree, or as the cloud of
their occupied voxel centres."""

from __future__ import annotations

from pathlib import Path
from typing import Union

import numpy as np

from dronument import _core
from dronument.io.cloud import Cloud

PathLike = Union[str, Path]


def read_octree(path: PathLike) -> _core.OccupancyMap:
    """The octree of an OctoMap file. Raises FileNotFoundError for a missing file and ValueError
    for one that is truncated, corrupt or not an occupancy octree."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no octree file at '{path}'")
    if path.suffix not in (".bt", ".ot"):
        raise ValueError(f"'{path}' is not an OctoMap file: expected the extension .bt or .ot")
    try:
        return _core.OccupancyMap.load(str(path))
    except RuntimeError as error:
        raise ValueError(str(error)) from None


def read(path: Path) -> Cloud:
    """The occupied voxel centres of an OctoMap file as a cloud."""
    return Cloud(points=np.asarray(read_octree(path).occupied_voxel_centers()), source=str(path))
