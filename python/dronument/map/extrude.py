# SPDX-License-Identifier: BSD-3-Clause
"""3-D survey clouds extruded from 2-D laser logs: the walls seen by the scans raised between a
floor and a ceiling plane, with the scans as stations so that map preparation carves free space."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument.io.carmen import CarmenLog, scan_indices, scan_returns
from dronument.io.cloud import Cloud

_KEY_OFFSET = (
    1 << 30
)  #: 2-D grid cells are packed into one int64: (ix + offset) << 31 | (iy + offset)
DENSE_PLANE_CELLS = (
    16_000_000  #: floor cells are collected on a dense grid up to this size (64 MB), else sparsely
)


def _cells(xy: NDArray[np.float64], step: float) -> NDArray[np.int64]:
    ij = np.floor(xy / step).astype(np.int64) + _KEY_OFFSET
    return (ij[:, 0] << 31) | ij[:, 1]


def _cell_centres(keys: NDArray[np.int64], step: float) -> NDArray[np.float64]:
    i = (keys >> 31) - _KEY_OFFSET
    j = (keys & ((1 << 31) - 1)) - _KEY_OFFSET
    return (np.stack([i, j], axis=1).astype(np.float64) + 0.5) * step


def _nearest_per_cell(keys, dist, scan):
    """For each distinct cell, the entry of least distance: (keys, dist, scan), keys sorted."""
    order = np.lexsort((dist, keys))
    keys, dist, scan = keys[order], dist[order], scan[order]
    first = np.ones(len(keys), bool)
    first[1:] = keys[1:] != keys[:-1]
    return keys[first], dist[first], scan[first]


def _beams(log, idx, origin, free_range_m, sample_m):
    """Every beam of scans idx as origin, direction, sample count (samples at 0, sample_m, ...
    < length), scan."""
    ranges = log.range_m[idx].astype(np.float64)
    length = np.where(np.isfinite(ranges), ranges, free_range_m).ravel()
    scan = np.repeat(np.arange(len(idx)), log.n_beams)
    phi = (log.pose[idx, 2][:, None] + log.angles_rad[None, :]).ravel()
    direction = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    return origin[scan], direction, np.ceil(length / sample_m).astype(np.int64), length, scan


def _free_cells(log, idx, origin, step_m, free_range_m, dense_limit=None):
    """The plane cells crossed by the beams of scans idx (sampled every half cell), each with the
    scan (position in idx) whose beam crossed it closest to its laser: (cell keys, sorted;
    scans)."""
    sample = step_m / 2.0
    start, direction, counts, length, scan = _beams(log, idx, origin, free_range_m, sample)
    ends = start + length[:, None] * direction
    low = np.floor(np.minimum(start.min(axis=0), ends.min(axis=0)) / step_m).astype(np.int64)
    high = np.floor(np.maximum(start.max(axis=0), ends.max(axis=0)) / step_m).astype(np.int64)
    nx, ny = (high - low + 1).tolist()
    if nx * ny > (DENSE_PLANE_CELLS if dense_limit is None else dense_limit):
        return _free_cells_sparse(start, direction, counts, scan, step_m, sample)
    # Dense grid, filled ring by ring (the k-th sample of every beam at once), nearest ring first:
    # the first scan to reach a cell is the one that crossed it closest to its laser.
    order = np.argsort(-counts, kind="stable")
    start, direction, counts, scan = start[order], direction[order], counts[order], scan[order]
    owner = np.full(nx * ny, -1, np.int64)
    negative = -counts
    for k in range(int(counts[0]) if len(counts) else 0):
        m = int(np.searchsorted(negative, -k, side="left"))  # beams with more than k samples
        xy = start[:m] + (k * sample) * direction[:m]
        ij = np.floor(xy / step_m).astype(np.int64) - low
        flat = ij[:, 0] * ny + ij[:, 1]
        new = owner[flat] < 0
        owner[flat[new]] = scan[:m][new]
    flat = np.flatnonzero(owner >= 0)
    ij = np.stack([flat // ny, flat % ny], axis=1) + low + _KEY_OFFSET
    keys = (ij[:, 0] << 31) | ij[:, 1]
    order = np.argsort(keys)
    return keys[order], owner[flat][order]


def _free_cells_sparse(start, direction, counts, scan, step_m, sample, chunk_samples=2_000_000):
    """As _free_cells for an area too large for a dense grid: samples in chunks, merged by
    sorting."""
    best = (np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64))
    cumulative = np.cumsum(counts)
    first = 0
    while first < len(counts):
        done = int(cumulative[first - 1]) if first else 0
        last = max(first + 1, int(np.searchsorted(cumulative, done + chunk_samples, side="right")))
        c = counts[first:last]
        ray = np.repeat(np.arange(first, last), c)
        t = (np.arange(len(ray)) - np.repeat(np.cumsum(c) - c, c)) * sample
        xy = start[ray] + t[:, None] * direction[ray]
        chunk = _nearest_per_cell(_cells(xy, step_m), t, scan[ray])
        best = _nearest_per_cell(*(np.concatenate([a, b]) for a, b in zip(best, chunk)))
        first = last
    return best[0], best[2]


def extrude_survey(
    log: CarmenLog,
    indices: Optional[ArrayLike] = None,
    floor_z_m: float = 0.0,
    ceiling_z_m: float = 3.0,
    spacing_m: float = 0.05,
    plane_spacing_m: Optional[float] = None,
    free_range_m: float = 10.0,
    stations: str = "scans",
    max_points: int = 20_000_000,
) -> Cloud:
    """A 3-D survey cloud from a 2-D one: walls extruded between a floor and a ceiling plane.

    The returns of the selected scans are thinned on a 2-D grid of `spacing_m` (one return per
    cell: the shortest, usually the most accurate, and a measured point, not an average that
    would cut corners), so the cloud grows with the walls seen, not with the number of scans;
    each kept return becomes a vertical column from `floor_z_m` to `ceiling_z_m`, both included,
    at most `spacing_m` apart. The floor and the ceiling are sampled at the centres of the
    `plane_spacing_m` cells the beams crossed (sampled every half cell from the laser to the
    return; a no-return beam counts as free for `free_range_m`), so they cover the observed free
    area only. `plane_spacing_m` defaults to `spacing_m`: planes as dense as the walls survive the
    statistical outlier removal of :func:`dronument.map.prepare.prepare_map`, which drops much of a
    floor twice as sparse as the walls (and then finds no floor plane).

    `stations`: "scans" (default) gives each point the scan that measured it as its station --
    for a wall column the scan of the kept return, for a floor or ceiling cell the scan whose
    beam crossed it closest to the laser -- with station origins at the selected scans' laser
    positions at mid-height (row k is scan ``indices[k]``). The straight segment from such a
    station to its point then lies in the vertical plane of a laser beam, above or below it,
    which is free space if the walls are vertical, so map preparation can carve free space along
    it (and averages points per station); "none" leaves all points without a station (-1: no
    free space is derived from them).

    Raises ValueError for a ceiling not above the floor, non-positive spacings or free range, scan
    indices out of range, no return in the selected scans, or a cloud of more than `max_points`.
    """
    plane_spacing_m = spacing_m if plane_spacing_m is None else plane_spacing_m
    for name, value in (
        ("spacing_m", spacing_m),
        ("plane_spacing_m", plane_spacing_m),
        ("free_range_m", free_range_m),
    ):
        if not (
            isinstance(value, (int, float, np.floating, np.integer))
            and math.isfinite(value)
            and value > 0
        ):
            raise ValueError(f"{name} must be a positive number of metres, got {value!r}")
    if not (math.isfinite(floor_z_m) and math.isfinite(ceiling_z_m)):
        raise ValueError(
            f"floor_z_m and ceiling_z_m must be finite, got {floor_z_m} and {ceiling_z_m}"
        )
    if ceiling_z_m <= floor_z_m:
        raise ValueError(f"the ceiling ({ceiling_z_m} m) must lie above the floor ({floor_z_m} m)")
    if stations not in ("scans", "none"):
        raise ValueError(f"stations must be 'scans' or 'none', got {stations!r}")
    idx = scan_indices(log, indices)
    if len(idx) == 0:
        raise ValueError("no scans selected: indices is empty")

    xy, scan, r, _, origin = scan_returns(log, idx, "world")
    if len(xy) == 0:
        raise ValueError(
            f"the {len(idx)} selected scans of '{log.source}' hold no return (all beams at max "
            "range)"
        )
    if np.abs(xy).max() / min(spacing_m, plane_spacing_m) >= _KEY_OFFSET:
        raise ValueError("the scan points lie too far from the origin for the chosen spacing")

    # Walls: one return per spacing_m cell, the shortest one; its scan is the point's station.
    _, _, best = _nearest_per_cell(_cells(xy, spacing_m), r, np.arange(len(r)))
    wall_xy, wall_scan = xy[best], scan[best]
    levels = int(math.ceil((ceiling_z_m - floor_z_m) / spacing_m - 1e-9)) + 1
    z = np.linspace(floor_z_m, ceiling_z_m, levels)

    free_keys, free_scan = _free_cells(log, idx, origin, plane_spacing_m, free_range_m)
    plane_xy = _cell_centres(free_keys, plane_spacing_m)
    total = len(wall_xy) * levels + 2 * len(plane_xy)
    if total > max_points:
        raise ValueError(
            f"the extruded cloud would have {total:,} points (more than "
            f"max_points={max_points:,}); hint: choose a coarser spacing_m / plane_spacing_m or "
            "fewer scans"
        )

    columns = np.empty((len(wall_xy), levels, 3))
    columns[:, :, :2] = wall_xy[:, None, :]
    columns[:, :, 2] = z[None, :]
    floor = np.column_stack([plane_xy, np.full(len(plane_xy), floor_z_m)])
    ceiling = np.column_stack([plane_xy, np.full(len(plane_xy), ceiling_z_m)])
    points = np.concatenate([columns.reshape(-1, 3), floor, ceiling])
    source = f"{log.source} (2-D scans extruded from {floor_z_m:g} m to {ceiling_z_m:g} m)"
    if stations == "none":
        return Cloud(points=points, source=source)
    station = np.concatenate([np.repeat(wall_scan, levels), free_scan, free_scan]).astype(np.int32)
    origins = np.column_stack([origin, np.full(len(origin), 0.5 * (floor_z_m + ceiling_z_m))])
    return Cloud(points=points, station=station, station_origins_m=origins, source=source)


__all__ = ["extrude_survey"]
