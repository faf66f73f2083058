# SPDX-License-Identifier: BSD-3-Clause
"""Local refinement (paper, "Local Refinement"): the scan-matching target taken from the map."""

from __future__ import annotations

from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument import _core
from dronument.core.arrays import points
from dronument.localization.settings import TargetSettings
from dronument.map.localization_map import LocalizationMap


def icp_target(
    lmap: LocalizationMap,
    p_sensor_map: ArrayLike,
    R_map_sensor: ArrayLike,
    settings: TargetSettings = TargetSettings(),
    method: str = "zbuffer",
    return_index: bool = False,
) -> Union[NDArray[np.float64], NDArray[np.int64]]:
    """The target points for a lidar at `p_sensor_map` turned by `R_map_sensor` (its z axis is
    the scan plane's normal). `method`: "zbuffer" (a range image of the slab's own points, the
    fast default), "octomap" (one castRay per point, the reference) or "slab" (Q_pla alone).
    With `return_index`, the indices into ``lmap.points_m`` instead of the points."""
    origin = np.asarray(p_sensor_map, np.float64).reshape(3)
    R = np.asarray(R_map_sensor, np.float64)
    if R.shape != (3, 3) or not np.isfinite(R).all() or not np.isfinite(origin).all():
        raise ValueError(
            "p_sensor_map must be 3 finite numbers and R_map_sensor a finite 3 x 3 rotation"
        )
    normal = R[:, 2]
    q = points(lmap.points_m, "map points")
    cfg = settings.native()
    if method == "zbuffer":
        index = _core.visible_target(q, origin, normal, cfg)
    elif method == "octomap":
        index = _core.visible_target_octomap(lmap.octree._map, q, origin, normal, cfg)
    elif method == "slab":
        index = _core.slab_points(q, origin, normal, cfg)
    else:
        raise ValueError(f"unknown target method {method!r}: use 'zbuffer', 'octomap' or 'slab'")
    index = np.asarray(index, np.int64)
    return index if return_index else q[index]
