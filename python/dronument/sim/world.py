# SPDX-License-Identifier: BSD-3-Clause
"""Simulated worlds: analytic solids that simulated sensors ray-cast into exactly.

The world is the ground truth. Localization maps come from a simulated survey of it; the
voxelized world (:meth:`World.voxelize`) is a reference octree for tests and benchmarks.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument import _core
from dronument.core.arrays import FloatArray, points, positive
from dronument.core.settings import to_native
from dronument.map.occupancy import OccupancyMap, RayHits

Primitive = _core.Primitive
HalfSpace = _core.HalfSpace
Material = _core.Material


@dataclass(frozen=True)
class ChurchParams:
    """Size parameters of the procedural church (metres); the floor is z = 0.

    The nave runs along +x from the west facade (x = 0) to the apse; y = 0 is its centre line.
    The vault crown is at ``nave_height_m + nave_width_m / 2``.
    """

    nave_length_m: float = 30.0
    nave_width_m: float = 10.0
    aisle_width_m: float = 4.0
    nave_height_m: float = 10.0
    aisle_height_m: float = 7.0
    bays: int = 6
    choir_loft: bool = True
    seed: int = 0

    def to_native(self) -> _core.ChurchParams:
        """The C++ params struct."""
        return to_native(self, _core.ChurchParams())


class World:
    """An immutable set of analytic solids (boxes, cylinders, clipped shells) with a uniform grid
    of solid lists for exact ray casts."""

    def __init__(
        self,
        primitives: Sequence[_core.Primitive] | None = None,
        name: str = "world",
        *,
        _native: _core.World | None = None,
    ):
        if _native is None:
            if not primitives:
                raise ValueError("a world needs at least one primitive")
            _native = _core.World(list(primitives), name)
        self._world = _native

    @property
    def name(self) -> str:
        return str(self._world.name)

    @property
    def primitives(self) -> list[_core.Primitive]:
        return list(self._world.primitives)

    def labels(self) -> list[str]:
        """The label of every primitive, in order."""
        return [p.label for p in self._world.primitives]

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """(min, max) corners of all solids, metres."""
        lo, hi = self._world.bounds()
        return np.asarray(lo), np.asarray(hi)

    def cast_rays(
        self, origins_m: ArrayLike, directions: ArrayLike, max_range_m: float = 25.0
    ) -> RayHits:
        """Exact ranges along N rays (origins (3,) shared or N x 3; directions N x 3)."""
        origins = points(origins_m, "origins_m", allow_single=True)
        dirs = points(directions, "directions")
        if origins.shape[0] not in (1, dirs.shape[0]):
            raise ValueError(
                "origins_m must be one point or have as many rows as directions "
                f"({dirs.shape[0]}), got {origins.shape[0]}"
            )
        ranges, hits = self._world.cast_rays(origins, dirs, positive(max_range_m, "max_range_m"))
        return RayHits(np.asarray(ranges), np.asarray(hits))

    def contains(self, p_map: ArrayLike) -> NDArray[np.bool_]:
        """True where a point lies inside a solid."""
        return np.asarray(self._world.contains(points(p_map, "p_map")))

    @classmethod
    def from_map(cls, octree: OccupancyMap, name: str = "voxel world") -> "World":
        """A world whose solids are the occupied voxels of `octree` (merged into boxes): a real
        building known only as an occupancy map becomes something sensors can fly through."""
        return cls(_native=_core.voxel_world(octree._map, name))

    def voxelize(self, resolution_m: float = 0.1) -> OccupancyMap:
        """Reference octree: every voxel a solid touches is occupied (no free space is known)."""
        native = self._world.voxelize(positive(resolution_m, "resolution_m"))
        return OccupancyMap(_native=native)

    def __repr__(self) -> str:
        return f"World(name={self.name!r}, primitives={len(self._world.primitives)})"


def church(params: ChurchParams | None = None, **overrides: float | int | bool) -> World:
    """The procedural church (the default world), deterministic for its parameters and seed.

    >>> world = church(seed=3, nave_length_m=36.0)
    """
    params = params or ChurchParams()
    if overrides:
        unknown = set(overrides) - set(asdict(params))
        if unknown:
            raise ValueError(
                f"unknown church parameter(s) {sorted(unknown)}; known: {sorted(asdict(params))}"
            )
        params = ChurchParams(**{**asdict(params), **overrides})
    return World(_native=_core.make_church(params.to_native()))
