# SPDX-License-Identifier: BSD-3-Clause
"""Global localization: Monte Carlo localization in 4 DoF (x, y, z, yaw) in a prepared 3-D map,
fed sensor messages one by one or a whole flight (paper, "Monte Carlo Localization")."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument import _core
from dronument.core.columns import from_columns
from dronument.io.flight import Flight
from dronument.localization.settings import LocalizerSettings
from dronument.localization.status import MclStatus
from dronument.localization.streams import MessageFed
from dronument.map.localization_map import LocalizationMap, octree_of
from dronument.map.occupancy import OccupancyMap

FloatArray = NDArray[np.float64]


def flight_space(
    map_: Union[LocalizationMap, OccupancyMap],
    clearance_m: float = 0.5,
    min_height_m: float = 0.5,
    max_height_m: float = 6.0,
) -> FloatArray:
    """Centres (N x 3, map frame) of the free voxels where a vehicle may fly: at least
    `clearance_m` from anything occupied or unknown, between the heights above the floor below."""
    return np.asarray(
        _core.flight_space(
            octree_of(map_)._map, float(clearance_m), float(min_height_m), float(max_height_m)
        )
    )


@dataclass
class GlobalTrack:
    """MCL estimates over time, map frame: one row per update."""

    t_s: FloatArray
    p_map: FloatArray
    yaw_rad: FloatArray
    covariance: FloatArray  #: N x 4 x 4 over (x, y, z, yaw)
    status: NDArray[np.int32]  #: MclStatus codes
    particles: NDArray[np.int32]
    cluster_weight: FloatArray
    w_slow: FloatArray
    w_fast: FloatArray
    extra: dict[str, NDArray[Any]] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_s)

    def status_names(self) -> list[str]:
        return MclStatus.labels(self.status)


class GlobalLocalizer(MessageFed):
    """Monte Carlo localization driven by IMU dead reckoning, against a prepared map.

    Feed messages in time order (``add_imu``, ``add_range``, ``add_scan``) or a whole flight
    (``run``); read the estimates with ``track()``. Without ``set_initial_pose`` it starts
    globally: particles over the map's free space at flying heights."""

    def __init__(
        self,
        map_: Union[LocalizationMap, OccupancyMap],
        settings: Union[LocalizerSettings, dict[str, Any], None] = None,
        seed: int = 0,
    ):
        if settings is None:
            settings = LocalizerSettings()
        elif isinstance(settings, dict):
            settings = LocalizerSettings.from_dict(settings)
        self.settings = settings
        self.octree = octree_of(map_)
        self._native = _core.GlobalLocalizer(self.octree._map, settings.native(), int(seed))

    def add_scan(
        self,
        t_s: float,
        range_m: ArrayLike,
        angle_min_rad: float,
        angle_increment_rad: float,
        time_increment_s: float,
    ) -> int:
        """A lidar scan (first beam at `t_s`); returns how many MCL updates it caused."""
        return int(
            super().add_scan(t_s, range_m, angle_min_rad, angle_increment_rad, time_increment_s)
        )

    def run(self, flight: Flight, progress: bool = True, chunk_s: float = 5.0) -> GlobalTrack:
        """Localize a whole flight (its streams merged in time order) and return the track."""
        self._feed(flight, progress, chunk_s)
        return self.track()

    def track(self) -> GlobalTrack:
        """Every estimate so far."""
        return from_columns(GlobalTrack, self._native.estimates(0))

    def hypotheses(self, index: int) -> FloatArray:
        """The poses a global scan match found at estimate `index` (a convergence check or a
        proposal), rows (x, y, z, yaw, score), best first; for a check the cluster's own pose comes
        first. No rows where no match was made (the track's ``extra["hypotheses"]`` counts them)."""
        n = self._native.num_estimates
        if not isinstance(index, (int, np.integer)) or not -n <= int(index) < n:
            raise ValueError(f"index must be an estimate's index in [{-n}, {n}), got {index!r}")
        return np.asarray(self._native.hypotheses(int(index) % n))

    def particles(self) -> FloatArray:
        """Current particles as rows (x, y, z, yaw, weight), map frame."""
        return np.asarray(self._native.particles())

    def navigator_state(self) -> dict[str, Any]:
        """The inertial navigator's state (its own frame until MCL has converged)."""
        return dict(self._native.navigator_state())
