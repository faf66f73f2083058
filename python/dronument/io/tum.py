# SPDX-License-Identifier: BSD-3-Clause
"""Trajectory files: TUM (`t x y z qx qy qz qw`) and KITTI (a 3 x 4 pose matrix per line), as
evo reads and writes them."""

from __future__ import annotations

from pathlib import Path
from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument.core.geometry import quat_to_matrix

FloatArray = NDArray[np.float64]
PathLike = Union[str, Path]


def read_tum(path: PathLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Times (s), N x 3 positions and N x 4 quaternions (x, y, z, w) of a TUM trajectory file
    (`t x y z qx qy qz qw` per line; `#` comments), in file order."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no TUM trajectory file at '{path}'")
    try:
        rows = np.loadtxt(path, ndmin=2, comments="#")
    except ValueError as error:
        raise ValueError(
            f"'{path}' is not a TUM trajectory (t x y z qx qy qz qw per line): {error}"
        ) from None
    if rows.size == 0:
        raise ValueError(f"'{path}' holds no poses")
    if rows.shape[1] != 8 or not np.isfinite(rows).all():
        raise ValueError(
            f"'{path}' is not a TUM trajectory: expected 8 finite numbers per line, got "
            f"{rows.shape[1]}"
        )
    q = rows[:, 4:8]
    if np.any(np.linalg.norm(q, axis=1) < 1e-9):
        raise ValueError(
            f"'{path}' has a zero quaternion (line {int(np.argmin(np.linalg.norm(q, axis=1))) + 1})"
        )
    return rows[:, 0], rows[:, 1:4], q


def read_tum_poses(path: PathLike) -> tuple[FloatArray, FloatArray]:
    """Times (s) and N x 4 x 4 poses of a TUM trajectory file."""
    t, p, q = read_tum(path)
    poses = np.tile(np.eye(4), (len(t), 1, 1))
    poses[:, :3, :3] = quat_to_matrix(q)
    poses[:, :3, 3] = p
    return t, poses


def write_tum(path: PathLike, t_s: ArrayLike, p_map: ArrayLike, yaw_rad: ArrayLike) -> Path:
    """A TUM trajectory file of positions and headings (roll and pitch zero), atomically."""
    t = np.asarray(t_s, np.float64)
    p = np.asarray(p_map, np.float64).reshape(-1, 3)
    yaw = np.asarray(yaw_rad, np.float64)
    if not (len(t) == len(p) == len(yaw)):
        raise ValueError(
            f"times, positions and headings differ in length ({len(t)}, {len(p)}, {len(yaw)})"
        )
    q = np.c_[np.zeros((len(t), 2)), np.sin(yaw / 2), np.cos(yaw / 2)]
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    np.savetxt(tmp, np.c_[t, p, q], fmt="%.9f", header="t x y z qx qy qz qw")
    tmp.replace(path)
    return path


def read_kitti(path: PathLike) -> FloatArray:
    """N x 4 x 4 poses from a KITTI file (one row of the 3 x 4 matrix [R | t] per line)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no KITTI pose file at '{path}'")
    try:
        rows = np.loadtxt(path, ndmin=2)
    except ValueError as error:
        raise ValueError(
            f"'{path}' is not a KITTI pose file (12 numbers per line): {error}"
        ) from None
    if rows.shape[1] != 12 or not np.isfinite(rows).all():
        raise ValueError(
            f"'{path}' is not a KITTI pose file: expected 12 finite numbers per line, got "
            f"{rows.shape[1]}"
        )
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :] = rows.reshape(-1, 3, 4)
    return poses
