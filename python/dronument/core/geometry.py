# SPDX-License-Identifier: BSD-3-Clause
"""Rotations and headings shared by the blocks: angles wrapped to [-pi, pi), the heading (z-y-x
yaw) of quaternions, and rotation matrices of quaternions (x, y, z, w order throughout)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def wrap_angle(angle: ArrayLike) -> FloatArray:
    """Angles (rad) wrapped to [-pi, pi)."""
    return (np.asarray(angle, np.float64) + np.pi) % (2 * np.pi) - np.pi


def yaw_of_quaternion(q: ArrayLike) -> FloatArray:
    """Headings (rad, z-y-x yaw) of N unit quaternions (x, y, z, w)."""
    q = np.asarray(q, np.float64)
    return np.arctan2(
        2 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]), 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    )


def quat_to_matrix(q: FloatArray) -> FloatArray:
    """N x 3 x 3 rotations of N unit quaternions (x, y, z, w)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=1),
        ],
        axis=1,
    )
