# SPDX-License-Identifier: BSD-3-Clause
"""Fuzz targets at the binding boundary: the bytes of an input decide a call's arguments.

An input is read by :class:`Fuzzed` as a stream of choices (shapes, dtypes, special values such
as NaN, inf, 1e18, a scan origin 150 m away, a billion particles); every byte string is a valid
call, so the mutations of `mutate.py` explore the arguments. Each target calls what a user calls
from Python: ``OccupancyMap.cast_rays``, ``OccupancyMap.from_points`` / ``insert_scan`` /
``insert_free`` / ``occupancy`` and the fast queries after them, ``prepare_map`` on a cloud, and a
``Localizer`` built from fuzzed settings and fed fuzzed messages. An error is clean when it is a
ValueError or TypeError whose message names one of the target's arguments or settings.
"""

from __future__ import annotations

import math
import zlib
from functools import lru_cache
from typing import Any, Callable, Sequence

import numpy as np

SPECIAL = (0.0, -1.0, math.nan, math.inf, -math.inf, 1e18, 1e308, -1e-300, 2.0**63, 1e6, 150.0)
DTYPES = (np.float32, np.int64, np.bool_, object, complex, "U3", "list")


class Fuzzed:
    """Choices read from bytes (zeros once the bytes run out, so every input decodes)."""

    def __init__(self, data: bytes):
        self.data, self.at = data, 0

    def byte(self) -> int:
        value = self.data[self.at] if self.at < len(self.data) else 0
        self.at += 1
        return value

    def u16(self) -> int:
        return self.byte() | self.byte() << 8

    def choice(self, options: Sequence[Any]) -> Any:
        return options[self.byte() % len(options)]

    def integer(self, lo: int, hi: int) -> int:
        return lo + self.u16() % (hi - lo + 1)

    def number(self, scale: float, special: bool = True) -> float:
        """Mostly a value in [-scale, scale]; one byte in 16 a special value (when `special`)."""
        kind = self.byte()
        if special and kind % 16 == 15:
            return SPECIAL[(kind >> 4) % len(SPECIAL)]
        return scale * (self.u16() / 32768.0 - 1.0)

    def positive(self, typical: float) -> float:
        value = self.number(typical)
        return value if self.byte() % 16 == 15 else abs(value)

    def _odd(self, value: np.ndarray) -> Any:
        """`value`, or one byte in 8 the same numbers in another dtype or as a list."""
        if self.byte() % 8:
            return value
        dtype = self.choice(DTYPES)
        if dtype == "U3":
            return value.astype(str)
        if dtype == "list":
            return value.tolist()
        with np.errstate(invalid="ignore", over="ignore"):
            return value.astype(dtype)

    def array(self, rows: int, cols: int, scale: float, offset: Sequence[float] = ()) -> Any:
        """Mostly a rows x cols float64 array around `offset`; one byte in 8 another shape (a
        row, a column more or less, 3-D, empty, a scalar, fewer rows), and another dtype."""
        shape_kind = self.byte()
        n = rows
        shape: tuple[int, ...] = (n, cols)
        if shape_kind % 8 == 0:
            n = self.integer(0, rows)
            shape = self.choice(
                (
                    (cols,),
                    (n, cols + 1),
                    (n, max(cols - 1, 1)),
                    (n, cols, 1),
                    (0, cols),
                    (),
                    (n, cols),
                )
            )
        size = int(np.prod(shape)) if shape else 1
        special = self.byte() % 4 == 0  # one array in 4 may hold special values
        values = np.array([self.number(scale, special) for _ in range(min(size, 48))] or [0.0])
        out = np.resize(values, size).reshape(shape)
        if offset and out.ndim and out.shape[-1] == len(offset):
            out = out + np.asarray(offset)
        return self._odd(out)

    def vector(self, n: int, scale: float, offset: Sequence[float] = ()) -> Any:
        """Mostly n float64 values around `offset`; else another length, shape or dtype."""
        kind = self.byte()
        shape: tuple[int, ...] = (n,)
        if kind % 8 == 0:
            shape = self.choice(((n + 1,), (max(n - 1, 0),), (n, 1), (), (0,)))
        size = int(np.prod(shape)) if shape else 1
        special = self.byte() % 4 == 0
        values = np.array([self.number(scale, special) for _ in range(size)] or [0.0])
        out = np.resize(values, size).reshape(shape)
        if offset and out.shape == (len(offset),):
            out = out + np.asarray(offset)
        return self._odd(out)


# --------------------------------------------------------------------------- fixtures (cached)
def _room_points(size_m: float = 4.0, step_m: float = 0.1) -> np.ndarray:
    """The walls, floor and ceiling of a size_m box room, sampled every step_m."""
    a = np.arange(-size_m / 2, size_m / 2 + 1e-9, step_m)
    u, v = (g.ravel() for g in np.meshgrid(a, a))
    h = size_m / 2
    faces = [np.c_[u, v, np.full_like(u, z)] for z in (-h, h)]
    faces += [np.c_[np.full_like(u, x), u, v] for x in (-h, h)]
    faces += [np.c_[u, np.full_like(u, y), v] for y in (-h, h)]
    return np.concatenate(faces) + [0.0, 0.0, h]


@lru_cache(maxsize=1)
def _room_map() -> Any:
    from dronument.map import OccupancyMap

    room = OccupancyMap.from_points(_room_points(), 0.1)
    room.prepare_fast_queries()
    return room


@lru_cache(maxsize=1)
def _localization_map() -> Any:
    from dronument.io.cloud import Cloud
    from dronument.map.prepare import prepare_map

    points = _room_points(6.0, 0.05)
    station = np.zeros(len(points), np.int32)
    cloud = Cloud(points, station=station, station_origins_m=np.array([[0.3, 0.2, 1.5]]))
    return prepare_map([cloud], progress=False)


# --------------------------------------------------------------------------------- the targets
def cast_rays(f: Fuzzed) -> None:
    room = _room_map()
    origins = f.array(f.integer(1, 16), 3, 3.0, (0.0, 0.0, 2.0))
    n = len(origins) if isinstance(origins, np.ndarray) and origins.ndim == 2 else 8
    directions = f.array(n if f.byte() % 4 else f.integer(0, 16), 3, 1.0)
    max_range_m = f.positive(10.0)
    method = f.choice(("fast", "octomap", "fast", "octomap", "bogus"))
    room.cast_rays(origins, directions, max_range_m, method=method)


def occupancy_map(f: Fuzzed) -> None:
    from dronument.map import OccupancyMap

    resolution_m = f.choice((0.1, 0.1, 0.05, 0.2)) if f.byte() % 8 else f.positive(0.1)
    scale = f.choice((3.0, 3.0, 20.0, 150.0, 1e4))
    built = OccupancyMap.from_points(f.array(f.integer(1, 64), 3, scale), resolution_m)
    for _ in range(f.integer(1, 3)):
        op = f.byte() % 4
        if op == 0:
            origin = f.array(1, 3, f.choice((1.0, 3.0, 150.0)))
            built.insert_scan(origin, f.array(f.integer(1, 32), 3, scale), f.positive(20.0))
        elif op == 1:
            built.insert_free(f.array(f.integer(1, 32), 3, scale))
        elif op == 2:
            built.insert_occupied(f.array(f.integer(1, 32), 3, scale))
        else:
            built.occupancy(f.array(f.integer(1, 32), 3, scale))
    if f.byte() % 2:
        built.cast_rays(
            f.array(1, 3, scale),
            f.array(4, 3, 1.0),
            f.positive(10.0),
            method=f.choice(("fast", "octomap")),
        )
    elif f.byte() % 2:
        built.distance_field()
        built.grid_states()


def prepare_map(f: Fuzzed) -> None:
    from dronument.io.cloud import Cloud
    from dronument.map.prepare import PrepareParams, prepare_map

    base = _room_points(4.0, f.choice((0.2, 0.2, 0.1)))
    if f.byte() % 2:
        scale = f.choice((1.0, 50.0, 1e4, 1e6))
        noise = f.array(len(base), 3, scale)
        with np.errstate(invalid="ignore", over="ignore"):
            try:
                points = base + np.asarray(noise, np.float64)
            except (TypeError, ValueError):
                points = noise
    else:
        points = f.array(f.integer(0, 1500), 3, f.choice((2.0, 50.0, 1e4, 1e6)))
    station_origins = f.array(f.integer(0, 3), 3, 3.0, (0.0, 0.0, 1.5))
    stations = (
        len(station_origins)
        if isinstance(station_origins, np.ndarray) and station_origins.ndim
        else 0
    )
    n = len(points) if isinstance(points, np.ndarray) and points.ndim else 0
    station = np.full(n, -1 if f.byte() % 3 == 0 or not stations else 0, np.int32)
    params: dict[str, Any] = {}
    for _ in range(f.integer(0, 3)):
        name = f.choice(
            ("granularity_m", "presample_m", "median_k", "outlier_k", "outlier_std", "max_beam_m")
        )
        value = f.number(8) if name.endswith("_k") else f.positive(0.1)
        params[name] = int(value) if name.endswith("_k") and math.isfinite(value) else value
    cloud = Cloud(points, station=station, station_origins_m=station_origins)
    prepare_map([cloud], PrepareParams(**params), progress=False)


LOCALIZER_SETTINGS = (
    ("global", "global_particles", 1e5, int),
    ("global", "scan_beams", 60, int),
    ("global", "update_interval_s", 0.1, float),
    ("global", "lidar_max_range_m", 25.0, float),
    ("global", "range_median", 5, int),
    ("mcl", "min_particles", 300, int),
    ("mcl", "max_particles", 1e5, int),
    ("mcl", "search_min_particles", 5000, int),
    ("mcl", "bin_xy_m", 0.5, float),
    ("mcl", "beam_max_range_m", 25.0, float),
    ("mcl", "kld_epsilon", 0.05, float),
    ("pipeline", "none", 0, float),
)
HUGE_COUNTS = (10**9, 2**31, 2**63, -1, 0, math.inf, math.nan, "many")


def localizer(f: Fuzzed) -> None:
    from dronument.localization import Localizer

    global_settings: dict[str, Any] = {}
    for _ in range(f.integer(0, 2)):
        section, name, typical, kind = f.choice(LOCALIZER_SETTINGS)
        if section == "pipeline":
            continue
        value: Any = f.choice(HUGE_COUNTS) if f.byte() % 3 == 0 else abs(f.number(typical))
        if kind is int and isinstance(value, float) and np.isfinite(value):
            value = int(value)
        if section == "mcl":
            global_settings.setdefault("mcl", {})[name] = value
        else:
            global_settings[name] = value
    loc = Localizer(_localization_map(), global_settings=global_settings, seed=f.byte())
    if f.byte() % 2:
        loc.set_initial_pose(
            f.vector(3, 0.3, (0.3, 0.2, 1.5)),
            f.number(3.0),
            f.vector(4, 0.2) if f.byte() % 4 == 0 else (0.2, 0.2, 0.1, 0.05),
            f.choice((1000, 500, 1000, 500, 10**9, -5, 0)),
        )
    t = 0.0
    for _ in range(f.integer(1, 40)):
        t += f.choice((0.01,) * 12 + (0.05, -0.5, 0.0, 1e9))
        kind = f.byte() % 4
        if kind <= 1:
            loc.add_imu(t, f.vector(3, 0.1), f.vector(3, 0.5, (0.0, 0.0, 9.81)))
        elif kind == 2:
            loc.add_range(t, bool(f.byte() % 2), f.positive(2.0))
        else:
            loc.add_scan(
                t,
                f.vector(f.choice((60, 60, 360, 5, 0)), 1.0, ())
                if f.byte() % 8
                else f.array(8, 3, 3.0),
                -abs(f.number(3.2)),
                f.positive(0.0175),
                f.positive(1e-4),
            )
    loc.result()


TARGETS: dict[str, tuple[Callable[[Fuzzed], None], tuple[str, ...]]] = {
    "cast_rays": (cast_rays, ("origins_m", "directions", "max_range_m", "method")),
    "occupancy_map": (
        occupancy_map,
        ("p_map", "origin_m", "max_range_m", "resolution_m", "origins_m", "directions", "grid"),
    ),
    "prepare_map": (
        prepare_map,
        (
            "points",
            "survey",
            "station",
            "granularity_m",
            "presample_m",
            "median_k",
            "outlier_k",
            "outlier_std",
            "max_beam_m",
            "grid",
            "coordinates",
        ),
    ),
    "localizer": (
        localizer,
        (
            "particles",
            "scan_beams",
            "update_interval_s",
            "range",
            "bin_xy_m",
            "kld_epsilon",
            "gyro_rps",
            "accel_mps2",
            "t_s",
            "p_map",
            "sigma",
            "yaw_rad",
            "angle",
            "time_increment_s",
            "scan",
            "setting",
            "time went backwards",
        ),
    ),
}


def seeds(target: str, count: int = 6) -> list[bytes]:
    """Seed inputs: the all-defaults call and a few seeded random byte strings."""
    rng = np.random.default_rng(zlib.crc32(target.encode()))
    out = [bytes(256)]
    for _ in range(count - 1):
        out.append(rng.integers(0, 256, 256, dtype=np.uint8).tobytes())
    return out
