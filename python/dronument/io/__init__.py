# SPDX-License-Identifier: BSD-3-Clause
"""File formats: survey clouds (E57, LAS/LAZ, PCD, PLY, XYZ/CSV text, OctoMap), flight logs
(ROS bags), trajectory files (TUM, KITTI) and 2-D laser logs (CARMEN, in
:mod:`dronument.io.carmen`).

Every survey-cloud reader returns a :class:`dronument.io.cloud.Cloud` in float64, drops
non-finite points and raises FileNotFoundError for a missing file and ValueError naming the file
and the problem for an unreadable one. Sizes and counts a file states (PLY and PCD element
counts, LAS point counts and records, octree node streams, bag records and chunks) are checked
against the file's length before anything is allocated from them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable, Union

import numpy as np

from dronument.io import octree, pcd, ply, text
from dronument.io.cloud import Cloud
from dronument.io.flight import Flight
from dronument.io.flightlog import read_flight, write_flight
from dronument.io.tum import read_kitti, read_tum, read_tum_poses, write_tum

PathLike = Union[str, Path]

_READERS: dict[str, Callable[[Path], Cloud]] = {
    ".pcd": pcd.read,
    ".ply": ply.read,
    ".xyz": text.read,
    ".txt": text.read,
    ".csv": text.read,
    ".pts": text.read,
}


def _read_e57(path: Path) -> Cloud:
    from dronument.io import e57

    return e57.read(path)


def _read_las(path: Path) -> Cloud:
    from dronument.io import las

    return las.read(path)


_READERS.update(
    {
        ".e57": _read_e57,
        ".las": _read_las,
        ".laz": _read_las,
        ".bt": octree.read,
        ".ot": octree.read,
    }
)
SUPPORTED = tuple(sorted(_READERS))


def read_cloud(path: PathLike) -> Cloud:
    """Read a survey cloud; the format follows the file extension (see SUPPORTED)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no point cloud file at '{path}'")
    reader = _READERS.get(path.suffix.lower())
    if reader is None:
        raise ValueError(
            f"unsupported point cloud format '{path.suffix}' for '{path}'; supported: "
            f"{', '.join(SUPPORTED)}"
        )
    if path.stat().st_size == 0:
        raise ValueError(f"'{path}' is empty")
    try:
        cloud = reader(path)
    except ValueError as error:  # a check deep in a reader (Cloud's own) may not name the file
        if str(path) in str(error):
            raise
        raise ValueError(f"'{path}': {error}") from None
    finite = np.isfinite(cloud.points).all(axis=1)
    if not finite.any():
        raise ValueError(f"'{path}' holds no finite points ({len(cloud)} read, all NaN or inf)")
    return cloud if finite.all() else cloud.select(finite)


def write_cloud(cloud: Cloud, path: PathLike) -> Path:
    """Write `cloud` as binary PLY or PCD (by extension), through a temporary file."""
    path = Path(path)
    writers = {".ply": ply.write, ".pcd": pcd.write}
    if path.suffix.lower() not in writers:
        raise ValueError(f"cannot write '{path}': use .ply or .pcd")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write '{path}': the folder '{path.parent}' does not exist")
    tmp = path.with_name(path.name + ".tmp")
    try:
        writers[path.suffix.lower()](cloud, tmp)
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


__all__ = [
    "SUPPORTED",
    "Cloud",
    "Flight",
    "read_cloud",
    "read_flight",
    "read_kitti",
    "read_tum",
    "read_tum_poses",
    "write_cloud",
    "write_flight",
    "write_tum",
]
