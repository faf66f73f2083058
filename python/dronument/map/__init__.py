# SPDX-License-Identifier: BSD-3-Clause
"""Maps: the occupancy octree (:class:`OccupancyMap`), the prepared localization map
(:class:`LocalizationMap`, ``.dmap`` files), map preparation from a survey (:func:`prepare_map`)
and 3-D surveys extruded from 2-D laser logs (:func:`extrude_survey`)."""

from dronument.map.extrude import extrude_survey
from dronument.map.localization_map import LocalizationMap, octree_of
from dronument.map.occupancy import OccupancyMap, RayHits
from dronument.map.prepare import PrepareParams, prepare_map

__all__ = [
    "LocalizationMap",
    "OccupancyMap",
    "PrepareParams",
    "RayHits",
    "extrude_survey",
    "octree_of",
    "prepare_map",
]
