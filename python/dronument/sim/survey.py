# SPDX-License-Identifier: BSD-3-Clause
"""Simulated terrestrial laser surveys: what a TLS would record from a few stations in a world.

A map for simulated experiments is prepared from such a survey, never from the world itself:
the survey has occlusion shadows, range noise and stray returns, as a real one does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike
from tqdm.auto import tqdm

from dronument.io.cloud import Cloud
from dronument.map.occupancy import OccupancyMap, RayHits


class RayTarget(Protocol):
    def cast_rays(
        self, origins_m: ArrayLike, directions: ArrayLike, max_range_m: float = 25.0
    ) -> RayHits: ...


@dataclass(frozen=True)
class TlsScanner:
    """A rotating-head terrestrial laser scanner (defaults: a Leica/FARO class full-dome scan)."""

    vertical_fov_deg: float = (
        300.0  #: the head sweeps fov/2 each side of the zenith: elevations 90 - fov/2 ... 90
    )
    azimuth_step_deg: float = 0.2
    elevation_step_deg: float = 0.2
    range_noise_m: float = 0.003  #: 1-sigma, plus `range_noise_ppm` of the range
    range_noise_ppm: float = 30.0
    max_range_m: float = 120.0
    min_range_m: float = 0.6
    stray_fraction: float = (
        2e-4  #: returns at a random distance along the beam (dust, mixed pixels)
    )

    def __post_init__(self) -> None:
        for name in ("vertical_fov_deg", "azimuth_step_deg", "elevation_step_deg", "max_range_m"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TlsScanner.{name} must be positive, got {getattr(self, name)}")
        if not 0 < self.vertical_fov_deg <= 360:
            raise ValueError("TlsScanner.vertical_fov_deg must lie in (0, 360]")
        if self.range_noise_m < 0 or self.range_noise_ppm < 0 or not 0 <= self.stray_fraction < 1:
            raise ValueError(
                "TlsScanner noise parameters must be non-negative (stray_fraction < 1)"
            )

    def directions(self) -> np.ndarray:
        """Unit beam directions of one full scan (azimuth x elevation grid)."""
        azimuth = np.deg2rad(np.arange(0.0, 360.0, self.azimuth_step_deg))
        lowest = max(
            90.0 - 0.5 * self.vertical_fov_deg, -90.0
        )  # a cone below the tripod stays blind
        elevation = np.deg2rad(np.arange(lowest, 90.0 + 1e-9, self.elevation_step_deg))
        az, el = np.meshgrid(azimuth, elevation, indexing="ij")
        return np.stack(
            [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1
        ).reshape(-1, 3)


def simulate_survey(
    target: RayTarget,
    stations_m: ArrayLike,
    scanner: TlsScanner = TlsScanner(),
    seed: int = 0,
    progress: bool = True,
) -> Cloud:
    """Scan `target` (a World, or an OccupancyMap such as a real building's octree) from each
    station and return the registered raw cloud with its station indices and origins."""
    stations = np.asarray(stations_m, np.float64).reshape(-1, 3)
    if len(stations) == 0 or not np.isfinite(stations).all():
        raise ValueError("stations_m must be one or more finite (x, y, z) positions")
    rng = np.random.default_rng(seed)
    dirs = scanner.directions()
    parts, station_index = [], []
    for s, origin in enumerate(tqdm(stations, desc="survey", unit="station", disable=not progress)):
        hits = target.cast_rays(origin, dirs, scanner.max_range_m)
        keep = hits.hit & (hits.range_m >= scanner.min_range_m)
        r = hits.range_m[keep]
        r = r + rng.normal(0.0, 1.0, len(r)) * (
            scanner.range_noise_m + scanner.range_noise_ppm * 1e-6 * r
        )
        stray = rng.random(len(r)) < scanner.stray_fraction
        r[stray] *= rng.uniform(0.05, 0.95, int(stray.sum()))
        parts.append(origin + r[:, None] * dirs[keep])
        station_index.append(np.full(len(r), s, np.int32))
    points = np.concatenate(parts)
    if len(points) == 0:
        raise ValueError("the survey recorded no returns: are the stations inside the world?")
    return Cloud(
        points=points,
        station=np.concatenate(station_index),
        station_origins_m=stations,
        source="simulated survey",
    )


def church_stations(
    nave_length_m: float = 30.0, height_m: float = 1.6, count: int = 4, loft: bool = False
) -> np.ndarray:
    """Default scanner stations for the procedural church: along the nave, just off its centre
    line; with `loft`, one more on the choir loft (the west gallery hides the facade above it
    from the nave floor)."""
    if count < 1:
        raise ValueError("count must be at least 1")
    x = np.linspace(0.18, 0.88, count) * nave_length_m + 1.0
    y = np.where(np.arange(count) % 2 == 0, 0.4, -0.4)
    stations = np.stack([x, y, np.full(count, height_m)], axis=1)
    if loft:
        stations = np.vstack([stations, [2.5, 0.0, 4.35 + height_m]])
    return stations


def free_space_stations(
    octree: OccupancyMap, count: int, height_m: float = 1.2, clearance_m: float = 0.6, seed: int = 0
) -> np.ndarray:
    """Scanner stations spread over the free space of a building known as an occupancy map:
    free voxels `height_m` (+-0.1 m) above the floor below them, at least `clearance_m` from
    any occupied voxel, chosen by farthest-point sampling from a seeded first station."""
    if count < 1:
        raise ValueError("count must be at least 1")
    states, origin = octree._map.grid_states()
    dist, _ = octree._map.distance_field()
    res = octree.resolution_m
    occupied = states == 2
    # Height above the nearest occupied voxel below, per voxel (inf where there is none).
    nz = states.shape[0]
    floor = np.full(states.shape[1:], -1, np.int64)
    height = np.full(states.shape, np.inf)
    for z in range(nz):
        height[z] = np.where(floor >= 0, (z - floor) * res, np.inf)
        floor = np.where(occupied[z], z, floor)
    ok = (states == 1) & (dist >= clearance_m) & (np.abs(height - height_m) <= 0.1 + res / 2)
    cells = np.argwhere(ok)
    if len(cells) == 0:
        raise ValueError(
            f"no free space {height_m} m above a floor with {clearance_m} m clearance for a station"
        )
    centers = origin + (cells[:, ::-1] + 0.5) * res
    rng = np.random.default_rng(seed)
    chosen = [int(rng.integers(len(centers)))]
    nearest = np.linalg.norm(centers - centers[chosen[0]], axis=1)
    for _ in range(1, count):
        chosen.append(int(np.argmax(nearest)))
        nearest = np.minimum(nearest, np.linalg.norm(centers - centers[chosen[-1]], axis=1))
    return centers[chosen]
