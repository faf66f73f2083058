# SPDX-License-Identifier: BSD-3-Clause
"""Where the vehicle may go, as far as the prepared map knows: a coarse grid (two map voxels a
cell) of cells whose every voxel the map knows to be free, kept `clearance_m` from anything
occupied or unknown (unknown space counts as occupied), and paths through it by the C++ A*
(:func:`dronument._core.plan_path`) with climbs no steeper than the front depth camera sees."""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import distance_transform_edt

from dronument import _core

FloatArray = NDArray[np.float64]


class FreeSpace:
    """The map's known free space for a vehicle centre: `clearance_m` from anything occupied or
    unknown, between `min_height_m` and `max_height_m` (map frame)."""

    def __init__(
        self,
        octree: Any,
        clearance_m: float = 0.9,
        max_elevation_deg: float = 25.0,
        min_height_m: float = -math.inf,
        max_height_m: float = math.inf,
        step: int = 2,
    ):
        if not (clearance_m > 0 and 0 < max_elevation_deg < 90 and step >= 1):
            raise ValueError("clearance_m, max_elevation_deg in (0, 90) and step >= 1 required")
        states, origin = octree.grid_states()
        nz, ny, nx = (s - s % step for s in states.shape)
        if min(nz, ny, nx) == 0:
            raise ValueError("the map is too small to plan in")
        free = states[:nz, :ny, :nx] == 1
        blocks = free.reshape(nz // step, step, ny // step, step, nx // step, step)
        coarse = blocks.all(axis=(1, 3, 5))
        self.resolution_m = float(octree.resolution_m) * step
        self.min_corner_m = np.asarray(origin, np.float64)
        # Distance from a cell centre to the nearest cell not wholly free, less that cell's
        # half diagonal: a lower bound of the clearance to anything not known free.
        dist = distance_transform_edt(coarse).astype(np.float32) * self.resolution_m
        self.clearance_grid = dist - 0.5 * math.sqrt(3.0) * self.resolution_m
        z = self.min_corner_m[2] + (np.arange(coarse.shape[0]) + 0.5) * self.resolution_m
        in_band = (z >= min_height_m) & (z <= max_height_m)
        self.clearance_m = float(clearance_m)
        self.max_elevation_rad = math.radians(max_elevation_deg)
        self.traversable = np.ascontiguousarray(
            ((self.clearance_grid >= clearance_m) & in_band[:, None, None]).astype(np.uint8)
        )
        self.shape_zyx = self.traversable.shape

    def _index(self, p_map: FloatArray) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        p = np.asarray(p_map, np.float64).reshape(-1, 3)
        ijk = np.floor((p - self.min_corner_m) / self.resolution_m).astype(np.int64)
        nz, ny, nx = self.shape_zyx
        inside = (ijk >= 0).all(axis=1) & (ijk[:, 0] < nx) & (ijk[:, 1] < ny) & (ijk[:, 2] < nz)
        return np.where(inside[:, None], ijk, 0), inside

    def clearance(self, p_map: ArrayLike) -> FloatArray:
        """Clearance (m) of each point to anything the map does not know free (-inf outside)."""
        ijk, inside = self._index(np.asarray(p_map, np.float64))
        c = self.clearance_grid[ijk[:, 2], ijk[:, 1], ijk[:, 0]].astype(np.float64)
        return np.where(inside, c, -np.inf)

    def clear(self, p_map: ArrayLike) -> NDArray[np.bool_]:
        """Whether a vehicle centre may be at each point."""
        ijk, inside = self._index(np.asarray(p_map, np.float64))
        return inside & (self.traversable[ijk[:, 2], ijk[:, 1], ijk[:, 0]] > 0)

    def segment_clear(self, a: ArrayLike, b: ArrayLike, limit_elevation: bool = True) -> bool:
        """Whether the straight way from `a` to `b` stays in the free space (and, by default,
        climbs no steeper than the camera's limit)."""
        return bool(
            _core.segment_traversable(
                self.traversable,
                self.min_corner_m,
                self.resolution_m,
                np.asarray(a, np.float64),
                np.asarray(b, np.float64),
                self.max_elevation_rad if limit_elevation else -1.0,
            )
        )

    def path(
        self,
        start_m: ArrayLike,
        goal_m: ArrayLike,
        blocked_m: Optional[ArrayLike] = None,
        blocked_radius_m: float = 0.0,
        snap_radius_m: float = 1.0,
    ) -> FloatArray:
        """Waypoints (K x 3) of a way from `start_m` to `goal_m` (straight when that is clear),
        avoiding `blocked_m` points by `blocked_radius_m`; an empty 0 x 3 array when none."""
        a, b = np.asarray(start_m, np.float64), np.asarray(goal_m, np.float64)
        if blocked_m is None and self.segment_clear(a, b):
            return np.array([a, b])
        if blocked_m is None:
            for way in (self.switchback(a, b), self.ramp_path(a, b)):
                if way is not None:
                    return way
        blocked = (
            np.zeros((0, 3))
            if blocked_m is None
            else np.asarray(blocked_m, np.float64).reshape(-1, 3)
        )
        return np.asarray(
            _core.plan_path(
                self.traversable,
                self.min_corner_m,
                self.resolution_m,
                a,
                b,
                max_elevation_rad=self.max_elevation_rad,
                snap_radius_m=snap_radius_m,
                blocked=np.ascontiguousarray(blocked),
                blocked_radius_m=float(blocked_radius_m),
            )
        )

    def switchback(self, a: ArrayLike, b: ArrayLike, headings: int = 36) -> Optional[FloatArray]:
        """A climb too steep for one straight segment as two (a ramp out and a ramp to the
        goal), each within the elevation limit and clear: the shortest of a fan of turning
        points around `a`; None when none is clear. A* climbs as steeply as the limit allows
        but wanders in place to do so (every climbing path of the same climb is equally
        long on the grid); a ramp is flown without stops."""
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        dz = b[2] - a[2]
        slope = math.tan(self.max_elevation_rad) * 0.95
        need = abs(dz) / slope  # horizontal run the climb needs
        best: Optional[tuple[float, FloatArray]] = None
        for r in np.linspace(0.5 * need, 1.0 * need + 2.0, 6):
            for psi in np.linspace(0.0, 2 * math.pi, headings, endpoint=False):
                m = a[:2] + r * np.array([math.cos(psi), math.sin(psi)])
                back = float(np.linalg.norm(b[:2] - m))
                if r + back < need:
                    continue
                mid = np.array([m[0], m[1], a[2] + dz * r / (r + back)])
                length = math.hypot(r, mid[2] - a[2]) + math.hypot(back, b[2] - mid[2])
                if best is not None and length >= best[0]:
                    continue
                if self.segment_clear(a, mid) and self.segment_clear(mid, b):
                    best = (length, np.array([a, mid, b]))
        return None if best is None else best[1]

    def ramp_path(self, a: ArrayLike, b: ArrayLike, headings: int = 36) -> Optional[FloatArray]:
        """A steep climb (or descent) as one straight ramp at the limit, flown first (or last),
        and a level way through the free space for the rest: the shortest of a fan of ramp
        headings whose ramp is clear; None when the climb is not steep or no ramp is clear."""
        a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
        dz = b[2] - a[2]
        slope = math.tan(self.max_elevation_rad) * 0.95
        need = abs(dz) / slope
        if np.linalg.norm(b[:2] - a[:2]) >= need:
            return None
        candidates = []
        for first in (dz > 0, dz <= 0):
            for psi in np.linspace(0.0, 2 * math.pi, headings, endpoint=False):
                direction = np.array([math.cos(psi), math.sin(psi)])
                if first:
                    m = np.r_[a[:2] + need * direction, b[2]]
                    ramp, rest = (a, m), (m, b)
                else:
                    m = np.r_[b[:2] + need * direction, a[2]]
                    ramp, rest = (m, b), (a, m)
                if self.segment_clear(*ramp):
                    est = float(np.linalg.norm(rest[1] - rest[0]))
                    candidates.append((est, first, ramp, rest))
        best: Optional[tuple[float, FloatArray]] = None
        for _, first, ramp, rest in sorted(candidates, key=lambda c: c[0])[:4]:
            level = np.asarray(
                _core.plan_path(
                    self.traversable,
                    self.min_corner_m,
                    self.resolution_m,
                    rest[0],
                    rest[1],
                    max_elevation_rad=self.max_elevation_rad,
                )
            )
            if len(level) == 0:
                continue
            way = np.vstack([ramp[0][None], level]) if first else np.vstack([level, ramp[1][None]])
            length = float(np.linalg.norm(np.diff(way, axis=0), axis=1).sum())
            if best is None or length < best[0]:
                best = (length, way)
        return None if best is None else best[1]

    def estimate_length_m(self, a: ArrayLike, b: ArrayLike) -> float:
        """A quick estimate of a way's length: straight, or the slope-limited climb."""
        d = np.asarray(b, np.float64) - np.asarray(a, np.float64)
        horizontal, vertical = math.hypot(d[0], d[1]), abs(d[2])
        need = vertical / math.tan(self.max_elevation_rad)
        if horizontal >= need:
            return math.hypot(horizontal, vertical)
        return vertical / math.sin(self.max_elevation_rad)
