# SPDX-License-Identifier: BSD-3-Clause
"""Point clouds as surveys give them: points, optional intensity and colour, scanner stations."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from dronument.core.arrays import is_numeric


@dataclass(frozen=True)
class Cloud:
    """An N x 3 float64 cloud in one frame, metres.

    `station[i]` indexes the row of `station_origins_m` from which point i was measured, or is
    -1 when the scanner position is unknown (then no free space can be derived from it).
    """

    points: NDArray[np.float64]
    intensity: Optional[NDArray[np.float32]] = None
    colour: Optional[NDArray[np.uint8]] = None
    station: NDArray[np.int32] = field(default_factory=lambda: np.zeros(0, np.int32))
    station_origins_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    source: str = ""

    def __post_init__(self) -> None:
        for name, cols in (("points", 3), ("station_origins_m", 3)):
            value = np.asarray(getattr(self, name))
            if not is_numeric(value):
                raise ValueError(f"a cloud's {name} must be numbers, got dtype {value.dtype}")
            if value.ndim != 2 or value.shape[1] != cols:
                raise ValueError(f"a cloud's {name} must be N x {cols}, got {value.shape}")
            object.__setattr__(self, name, np.asarray(value, np.float64))
        station = np.asarray(self.station)
        if station.ndim != 1 or not (station.size == 0 or np.issubdtype(station.dtype, np.integer)):
            raise ValueError(
                f"a cloud's station must be one integer per point, got {station.dtype} "
                f"{station.shape}"
            )
        object.__setattr__(self, "station", station.astype(np.int32, copy=False))
        n = len(self.points)
        if len(self.station) == 0 and n:
            object.__setattr__(self, "station", np.full(n, -1, np.int32))
        for name, value in (
            ("intensity", self.intensity),
            ("colour", self.colour),
            ("station", self.station),
        ):
            if value is not None and len(value) != n:
                raise ValueError(f"{name} has {len(value)} entries for {n} points")
        if len(self.station) and self.station.max(initial=-1) >= len(self.station_origins_m):
            raise ValueError("station indices exceed the number of station origins")

    def __len__(self) -> int:
        return len(self.points)

    def select(self, mask: NDArray[np.bool_]) -> "Cloud":
        """The points where `mask` is true."""
        return replace(
            self,
            points=self.points[mask],
            intensity=None if self.intensity is None else self.intensity[mask],
            colour=None if self.colour is None else self.colour[mask],
            station=self.station[mask],
        )

    def shifted(self, shift_m: NDArray[np.float64]) -> "Cloud":
        """The cloud with `shift_m` subtracted from points and station origins."""
        return replace(
            self, points=self.points - shift_m, station_origins_m=self.station_origins_m - shift_m
        )

    @staticmethod
    def concatenate(clouds: Sequence["Cloud"]) -> "Cloud":
        """One cloud of several.

        Station indices are renumbered; attributes are kept where all the clouds have them.
        """
        if not clouds:
            raise ValueError("nothing to concatenate: no clouds")
        stations, origins, offset = [], [], 0
        for c in clouds:
            stations.append(np.where(c.station >= 0, c.station + offset, -1).astype(np.int32))
            origins.append(c.station_origins_m)
            offset += len(c.station_origins_m)

        def both(name):
            if any(getattr(c, name) is None for c in clouds):
                return None
            return np.concatenate([getattr(c, name) for c in clouds])

        return Cloud(
            points=np.concatenate([c.points for c in clouds]),
            intensity=both("intensity"),
            colour=both("colour"),
            station=np.concatenate(stations),
            station_origins_m=np.concatenate(origins).reshape(-1, 3),
            source="; ".join(c.source for c in clouds if c.source),
        )
