# SPDX-License-Identifier: BSD-3-Clause
"""The whole localization pipeline (paper, "State Estimation"): global MCL, the local refinement
(scan-bundle ICP against the visible map slab, and the vertical estimate from the rangefinders),
and the linear Kalman filter that fuses them at IMU rate, with a health status for each stage."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Sequence, Union

import numpy as np
from numpy.typing import NDArray

from dronument import _core
from dronument.core.columns import concatenate, from_columns
from dronument.io.flight import Flight
from dronument.localization.mcl import GlobalTrack
from dronument.localization.settings import LocalizerSettings, PipelineSettings, TargetSettings
from dronument.localization.status import FusedStatus, LocalStatus
from dronument.localization.streams import MessageFed
from dronument.map.localization_map import LocalizationMap, octree_of

FloatArray = NDArray[np.float64]


@dataclass
class LocalTrack:
    """Local refinement (ICP) results, one row per run at its scan's end, map frame."""

    t_s: FloatArray
    pose: FloatArray  #: N x 3: x, y, yaw
    covariance: FloatArray  #: N x 3 x 3
    eps_m2: FloatArray  #: mean square distance of the final pairs
    disagreement_m: FloatArray  #: from the latest converged MCL estimate
    #: share of the bundle within fit_distance_m of the visible map at the fused pose (NaN: none)
    fit: FloatArray
    status: NDArray[np.int32]  #: LocalStatus codes
    icp_status: NDArray[np.int32]  #: IcpStatus codes
    points: NDArray[np.int32]
    target_points: NDArray[np.int32]
    correspondences: NDArray[np.int32]
    iterations: NDArray[np.int32]

    def __len__(self) -> int:
        return len(self.t_s)

    def status_names(self) -> list[str]:
        return LocalStatus.labels(self.status)


@dataclass
class VerticalTrack:
    """Vertical estimates at rangefinder rate."""

    t_s: FloatArray
    z_m: FloatArray
    status: NDArray[np.int32]  #: VerticalStatus codes
    obstacle_below: NDArray[np.bool_]
    down_stuck: NDArray[np.bool_]
    up_stuck: NDArray[np.bool_]

    def __len__(self) -> int:
        return len(self.t_s)


@dataclass
class FusedTrack:
    """The fused state at IMU rate, map frame: the localizer's output."""

    t_s: FloatArray
    p_map: FloatArray
    yaw_rad: FloatArray
    covariance: FloatArray  #: N x 4 x 4 over (x, y, z, yaw)
    status: NDArray[np.int32]  #: FusedStatus codes

    def __len__(self) -> int:
        return len(self.t_s)

    def status_names(self) -> list[str]:
        return FusedStatus.labels(self.status)


@dataclass
class PipelineResult:
    """The global, local, vertical and fused trajectories with covariances and health."""

    global_track: GlobalTrack
    local: LocalTrack
    vertical: VerticalTrack
    fused: FusedTrack

    @staticmethod
    def concatenate(parts: Sequence["PipelineResult"]) -> "PipelineResult":
        """The results of consecutive stretches of a flight (:meth:`Localizer.drain`) as one."""
        if not parts:
            raise ValueError("PipelineResult.concatenate: no results to join")
        return PipelineResult(
            global_track=concatenate(GlobalTrack, [p.global_track for p in parts]),
            local=concatenate(LocalTrack, [p.local for p in parts]),
            vertical=concatenate(VerticalTrack, [p.vertical for p in parts]),
            fused=concatenate(FusedTrack, [p.fused for p in parts]),
        )


class Localizer(MessageFed):
    """The full pipeline against a prepared map: MCL, local refinement and the Kalman filter.

    Feed messages in time order (``add_imu``, ``add_range``, ``add_scan``) or a whole flight
    (``run``); ``result()`` returns every stage's trajectory. Without ``set_initial_pose`` MCL
    starts globally; the local refinement and the filter start once MCL has converged."""

    def __init__(
        self,
        map_: LocalizationMap,
        settings: Union[PipelineSettings, dict[str, Any], None] = None,
        global_settings: Union[LocalizerSettings, dict[str, Any], None] = None,
        target: Optional[TargetSettings] = None,
        seed: int = 0,
    ):
        if not isinstance(map_, LocalizationMap):
            raise ValueError(
                "the full localizer needs a LocalizationMap (its survey points are the ICP "
                "target); prepare one with dronument.map.prepare.prepare_map"
            )
        if settings is None:
            settings = PipelineSettings()
        elif isinstance(settings, dict):
            settings = PipelineSettings.from_dict(settings)
        if global_settings is None:
            global_settings = LocalizerSettings()
        elif isinstance(global_settings, dict):
            global_settings = LocalizerSettings.from_dict(global_settings)
        self.settings, self.global_settings = settings, global_settings
        self.target = target or TargetSettings()
        self.octree = octree_of(map_)
        points = np.ascontiguousarray(map_.points_m, np.float64)
        self._native = _core.Localizer(
            self.octree._map, points, settings.native(global_settings, self.target), int(seed)
        )

    def run(self, flight: Flight, progress: bool = True, chunk_s: float = 5.0) -> PipelineResult:
        """Localize a whole flight (its streams merged in time order)."""
        self._feed(flight, progress, chunk_s)
        return self.result()

    def result(self) -> PipelineResult:
        """Every stage's estimates so far."""
        n = self._native
        return PipelineResult(
            global_track=from_columns(GlobalTrack, n.global_estimates()),
            local=from_columns(LocalTrack, n.local_estimates()),
            vertical=from_columns(VerticalTrack, n.vertical_estimates()),
            fused=from_columns(FusedTrack, n.fused_estimates()),
        )

    def drain(self) -> PipelineResult:
        """Every stage's estimates since the last drain (or the start), handed over and forgotten
        by the localizer; what it estimates next is unchanged. Drained piece by piece, a flight
        of any length localizes in bounded memory; :meth:`PipelineResult.concatenate` joins the
        pieces."""
        out = self._native.drain()
        return PipelineResult(
            global_track=from_columns(GlobalTrack, out["global"]),
            local=from_columns(LocalTrack, out["local"]),
            vertical=from_columns(VerticalTrack, out["vertical"]),
            fused=from_columns(FusedTrack, out["fused"]),
        )

    def target_points(self) -> FloatArray:
        """The current ICP target (map frame, horizontal)."""
        return np.asarray(self._native.target_points())

    def last_reference(self) -> tuple[FloatArray, FloatArray]:
        """The last scan bundle P (its own heading frame) and its weights."""
        p, w = self._native.last_reference()
        return np.asarray(p), np.asarray(w)
