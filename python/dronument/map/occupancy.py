# SPDX-License-Identifier: BSD-3-Clause
"""Occupancy maps over an OctoMap octree, with batch queries and two ray casters."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument import _core
from dronument.core.arrays import FloatArray, points, positive
from dronument.io.octree import read_octree

PathLike = Union[str, Path]
RayMethod = Literal["fast", "octomap"]


@dataclass(frozen=True)
class RayHits:
    """Results of a batch of ray casts, one row per ray."""

    range_m: FloatArray  #: distance to the hit, +inf where nothing was hit within range
    hit_map: FloatArray  #: N x 3 hit points in the map frame, NaN rows without a hit

    @property
    def hit(self) -> NDArray[np.bool_]:
        """True where the ray hit an occupied voxel."""
        return np.isfinite(self.range_m)


class OccupancyMap:
    """A 3-D occupancy map in the map frame (metres) backed by an OctoMap OcTree.

    Voxel states are unknown (-1), free (0) or occupied (1). Ray casting treats unknown space
    as passable, like OctoMap's ``castRay(..., ignoreUnknownCells=True)``.
    """

    def __init__(self, resolution_m: float = 0.1, *, _native: _core.OccupancyMap | None = None):
        self._map = (
            _native
            if _native is not None
            else _core.OccupancyMap(positive(resolution_m, "resolution_m"))
        )

    # -- files -------------------------------------------------------------------------------
    @classmethod
    def load(cls, path: PathLike) -> "OccupancyMap":
        """Load an OctoMap ``.bt`` or ``.ot`` file.

        Raises FileNotFoundError for a missing file and ValueError for one that is truncated,
        corrupt or not an occupancy octree.
        """
        native = read_octree(path)
        return cls(_native=native)

    def save(self, path: PathLike) -> Path:
        """Save to ``.bt`` (compact, max-likelihood) or ``.ot`` (full); written atomically."""
        path = Path(path)
        if path.suffix not in (".bt", ".ot"):
            raise ValueError(f"cannot save '{path}': use the extension .bt or .ot")
        if not path.parent.is_dir():
            raise FileNotFoundError(
                f"cannot save '{path}': the folder '{path.parent}' does not exist"
            )
        self._map.save(str(path))
        return path

    @classmethod
    def from_points(cls, p_map: ArrayLike, resolution_m: float = 0.1) -> "OccupancyMap":
        """A map whose occupied voxels are those holding the N x 3 points `p_map`."""
        result = cls(resolution_m)
        result.insert_occupied(p_map)
        return result

    # -- edits -------------------------------------------------------------------------------
    def insert_occupied(self, p_map: ArrayLike) -> None:
        """Mark the voxels holding the N x 3 points `p_map` occupied."""
        self._map.insert_occupied(points(p_map, "p_map"))

    def insert_free(self, p_map: ArrayLike) -> None:
        """Mark the voxels holding the N x 3 points `p_map` free."""
        self._map.insert_free(points(p_map, "p_map"))

    def insert_scan(self, origin_m: ArrayLike, p_map: ArrayLike, max_range_m: float) -> None:
        """Integrate a scan from `origin_m`: free along each ray, occupied at its end point."""
        origin = points(origin_m, "origin_m", allow_single=True)
        if origin.shape[0] != 1:
            raise ValueError(f"origin_m must be a single point, got {origin.shape[0]} rows")
        self._map.insert_scan(
            origin[0], points(p_map, "p_map"), positive(max_range_m, "max_range_m")
        )

    # -- properties --------------------------------------------------------------------------
    @property
    def resolution_m(self) -> float:
        """Edge of the finest voxel in metres."""
        return float(self._map.resolution_m)

    @property
    def num_leaves(self) -> int:
        return int(self._map.num_leaves)

    @property
    def num_occupied_leaves(self) -> int:
        """Occupied octree leaves (a pruned leaf may span several finest voxels)."""
        return int(self._map.num_occupied_leaves)

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """(min, max) corners of all known (free or occupied) voxels, metres."""
        lo, hi = self._map.bounds()
        return np.asarray(lo), np.asarray(hi)

    def occupied_bounds(self) -> tuple[FloatArray, FloatArray]:
        """(min, max) corners of the occupied voxels, metres."""
        lo, hi = self._map.occupied_bounds()
        return np.asarray(lo), np.asarray(hi)

    def occupied_voxel_centers(self) -> FloatArray:
        """N x 3 centers of all occupied finest-resolution voxels."""
        return np.asarray(self._map.occupied_voxel_centers())

    # -- queries -----------------------------------------------------------------------------
    def occupancy(self, p_map: ArrayLike) -> NDArray[np.int8]:
        """-1 unknown, 0 free, 1 occupied for each of the N x 3 points."""
        return np.asarray(self._map.occupancy(points(p_map, "p_map")))

    def cast_rays(
        self,
        origins_m: ArrayLike,
        directions: ArrayLike,
        max_range_m: float = 25.0,
        method: RayMethod = "fast",
    ) -> RayHits:
        """Cast N rays in one call.

        `origins_m` is one point (3,) shared by all rays or N x 3; `directions` N x 3 (any
        non-zero length). ``method="fast"`` walks a dense voxel grid with distance-field jumps
        and returns the distance to the entry point of the first occupied voxel;
        ``method="octomap"`` is OctoMap's castRay, ranging to the hit voxel's centre.
        """
        origins = points(origins_m, "origins_m", allow_single=True)
        dirs = points(directions, "directions")
        if origins.shape[0] not in (1, dirs.shape[0]):
            raise ValueError(
                "origins_m must be one point or have as many rows as directions "
                f"({dirs.shape[0]}), got {origins.shape[0]}"
            )
        max_range = positive(max_range_m, "max_range_m")
        if method == "fast":
            ranges, hits = self._map.cast_rays(origins, dirs, max_range)
        elif method == "octomap":
            ranges, hits = self._map.cast_rays_octomap(origins, dirs, max_range)
        else:
            raise ValueError(f"unknown ray casting method {method!r}: use 'fast' or 'octomap'")
        return RayHits(np.asarray(ranges), np.asarray(hits))

    def prepare_fast_queries(self) -> None:
        """Build the dense grid, distance field and fast ray caster now rather than lazily."""
        self._map.prepare_fast_queries()

    def distance_field(self) -> tuple[NDArray[np.float32], FloatArray]:
        """Distance to the nearest occupied voxel (metres) indexed [z, y, x], and the grid's min
        corner."""
        values, origin = self._map.distance_field()
        return values, np.asarray(origin)

    def grid_states(self) -> tuple[NDArray[np.uint8], FloatArray]:
        """Dense voxel states (0 unknown, 1 free, 2 occupied) indexed [z, y, x], and the min
        corner."""
        values, origin = self._map.grid_states()
        return values, np.asarray(origin)

    def __repr__(self) -> str:
        return (
            f"OccupancyMap(resolution_m={self.resolution_m}, "
            f"occupied_leaves={self.num_occupied_leaves})"
        )
