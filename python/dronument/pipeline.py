# SPDX-License-Identifier: BSD-3-Clause
"""The whole localization pipeline (paper, "State Estimation"): global MCL, the local refinement
(scan-bundle ICP against the visible map slab, and the vertical estimate from the rangefinders),
and the linear Kalman filter that fuses them at IMU rate, with a health status for each stage."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Optional, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument import _core
from dronument.config import build_settings
from dronument.flight import Flight
from dronument.localization import GlobalTrack, LocalizerSettings, MessageFed, _octree, _track
from dronument.localization_map import LocalizationMap
from dronument.refinement import TargetSettings

FloatArray = NDArray[np.float64]
LOCAL_STATUS = ("waiting", "ok", "invalid", "rejected", "reset")
ICP_STATUS = ("ok", "too_few_points", "too_few_correspondences", "not_converged")
VERTICAL_STATUS = ("both", "down", "up", "propagated")
FUSED_STATUS = ("uninitialized", "global", "local", "dead_reckoning")


@dataclass(frozen=True)
class BundleSettings:
    """The scan bundle: the last `scans` scans stitched by dead reckoning, isolated returns
    dropped, voxel sampled; each point weighted by the lidar's range noise."""

    scans: int = 3
    voxel_m: float = 0.12
    outlier_jump_m: float = 0.3
    min_range_m: float = 0.15
    max_range_m: float = 25.0
    noise_floor_m: float = 0.01
    noise_fraction: float = 0.01


@dataclass(frozen=True)
class IcpSettings:
    """Weighted point-to-point ICP on the horizontal plane and its rejectors."""

    max_iterations: int = 30
    max_correspondence_m: float = 0.3
    median_factor: float = 3.0
    median_floor_m: float = 0.05
    one_to_one: bool = True
    ransac: bool = True
    ransac_iterations: int = 25
    ransac_sample: int = 100
    ransac_threshold_m: float = 0.1
    kernel_m: float = 0.0
    translation_epsilon_m: float = 1e-3
    rotation_epsilon_rad: float = 5e-4
    min_correspondences: int = 30
    min_inlier_share: float = 0.3
    covariance_inflation: float = 2.0
    covariance_floor_xy_m: float = 0.005
    covariance_floor_yaw_rad: float = 0.001
    seed: int = 1


@dataclass(frozen=True)
class VerticalSettings:
    """z from the up and down rangefinders against the map (alpha-weighted least squares)."""

    interval_s: float = 0.02
    obstacle_gate_m: float = 0.15
    gate_m: float = 0.2
    sigma_m: float = 0.03
    sigma_up_only_m: float = 0.1
    stuck_readings: int = 20
    max_range_m: float = 40.0
    voxel_offset: float = 0.5
    ray_spread_m: float = 0.06
    agree_m: float = 0.1
    reacquire_after_s: float = 0.3
    reacquire_gate_m: float = 1.0


@dataclass(frozen=True)
class FusionSettings:
    """Process noise of the Kalman filter over (x, y, z, yaw)."""

    sigma_xy_m: float = 0.05
    sigma_z_m: float = 0.05
    sigma_yaw_rad: float = 0.01
    xy_per_m: float = 0.02


@dataclass(frozen=True)
class SupervisorSettings:
    """When each stage runs, which fixes the filter takes, and when it resets."""

    icp_interval_s: float = 0.1
    global_interval_s: float = 0.33
    max_eps_m2: float = 0.01
    max_disagreement_m: float = 0.5
    max_disagreement_yaw_rad: float = 0.2
    reset_after: int = 3
    mcl_inflation: float = 4.0
    mcl_gate: float = 25.0
    icp_gate: float = 25.0
    target_refresh_m: float = 0.5
    target_cell_m: float = 0.02
    raster_cell_m: float = 0.05
    normal_radius_m: float = 0.15
    fused_feeds_navigator: bool = True


@dataclass(frozen=True)
class PipelineSettings:
    """The local refinement and fusion; the global stage and the target have their own sections."""

    bundle: BundleSettings = BundleSettings()
    icp: IcpSettings = IcpSettings()
    vertical: VerticalSettings = VerticalSettings()
    fusion: FusionSettings = FusionSettings()
    supervisor: SupervisorSettings = SupervisorSettings()

    def native(self, global_localizer: LocalizerSettings = LocalizerSettings(),
               target: TargetSettings = TargetSettings()) -> dict[str, Any]:
        return {**asdict(self), "global_localizer": global_localizer.native(), "target": asdict(target)}

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "PipelineSettings":
        return build_settings(cls, settings, "pipeline")


def _names(codes: NDArray[Any], table: tuple[str, ...]) -> list[str]:
    return [table[int(c)] for c in codes]


@dataclass
class LocalTrack:
    """Local refinement (ICP) results, one row per run at its scan's end, map frame."""

    t_s: FloatArray
    pose: FloatArray  #: N x 3: x, y, yaw
    covariance: FloatArray  #: N x 3 x 3
    eps_m2: FloatArray  #: mean square distance of the final pairs
    disagreement_m: FloatArray  #: from the latest converged MCL estimate
    status: NDArray[np.int32]  #: index into LOCAL_STATUS
    icp_status: NDArray[np.int32]  #: index into ICP_STATUS
    points: NDArray[np.int32]
    target_points: NDArray[np.int32]
    correspondences: NDArray[np.int32]
    iterations: NDArray[np.int32]

    def __len__(self) -> int:
        return len(self.t_s)

    def status_names(self) -> list[str]:
        return _names(self.status, LOCAL_STATUS)


@dataclass
class VerticalTrack:
    """Vertical estimates at rangefinder rate."""

    t_s: FloatArray
    z_m: FloatArray
    status: NDArray[np.int32]  #: index into VERTICAL_STATUS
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
    status: NDArray[np.int32]  #: index into FUSED_STATUS

    def __len__(self) -> int:
        return len(self.t_s)

    def status_names(self) -> list[str]:
        return _names(self.status, FUSED_STATUS)


@dataclass
class PipelineResult:
    """The global, local, vertical and fused trajectories with covariances and health."""

    global_track: GlobalTrack
    local: LocalTrack
    vertical: VerticalTrack
    fused: FusedTrack


def _local(d: dict[str, Any]) -> LocalTrack:
    i32 = {k: np.asarray(d[k], np.int32) for k in ("status", "icp_status", "points", "target_points",
                                                    "correspondences", "iterations")}
    return LocalTrack(t_s=np.asarray(d["t_s"]), pose=np.asarray(d["pose"]).reshape(-1, 3),
                      covariance=np.asarray(d["covariance"]).reshape(-1, 3, 3), eps_m2=np.asarray(d["eps_m2"]),
                      disagreement_m=np.asarray(d["disagreement_m"]), **i32)


def _vertical(d: dict[str, Any]) -> VerticalTrack:
    return VerticalTrack(t_s=np.asarray(d["t_s"]), z_m=np.asarray(d["z_m"]), status=np.asarray(d["status"], np.int32),
                         obstacle_below=np.asarray(d["obstacle_below"], bool),
                         down_stuck=np.asarray(d["down_stuck"], bool), up_stuck=np.asarray(d["up_stuck"], bool))


def _fused(d: dict[str, Any]) -> FusedTrack:
    return FusedTrack(t_s=np.asarray(d["t_s"]), p_map=np.asarray(d["p_map"]).reshape(-1, 3),
                      yaw_rad=np.asarray(d["yaw_rad"]), covariance=np.asarray(d["covariance"]).reshape(-1, 4, 4),
                      status=np.asarray(d["status"], np.int32))


class Localizer(MessageFed):
    """The full pipeline against a prepared map: MCL, local refinement and the Kalman filter.

    Feed messages in time order (``add_imu``, ``add_range``, ``add_scan``) or a whole flight
    (``run``); ``result()`` returns every stage's trajectory. Without ``set_initial_pose`` MCL
    starts globally; the local refinement and the filter start once MCL has converged."""

    def __init__(self, map_: LocalizationMap, settings: Union[PipelineSettings, dict[str, Any], None] = None,
                 global_settings: Union[LocalizerSettings, dict[str, Any], None] = None,
                 target: Optional[TargetSettings] = None, seed: int = 0):
        if not isinstance(map_, LocalizationMap):
            raise ValueError("the full localizer needs a LocalizationMap (its survey points are the ICP target); "
                             "prepare one with dronument.prepare.prepare_map")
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
        self.octree = _octree(map_)
        points = np.ascontiguousarray(map_.points_m, np.float64)
        self._native = _core.Localizer(self.octree._map, points, settings.native(global_settings, self.target),
                                       int(seed))

    def run(self, flight: Flight, progress: bool = True, chunk_s: float = 5.0) -> PipelineResult:
        """Localize a whole flight (its streams merged in time order)."""
        self._feed(flight, progress, chunk_s)
        return self.result()

    def result(self) -> PipelineResult:
        """Every stage's estimates so far."""
        n = self._native
        return PipelineResult(global_track=_track(n.global_estimates()), local=_local(n.local_estimates()),
                              vertical=_vertical(n.vertical_estimates()), fused=_fused(n.fused_estimates()))

    def target_points(self) -> FloatArray:
        """The current ICP target (map frame, horizontal)."""
        return np.asarray(self._native.target_points())

    def last_reference(self) -> tuple[FloatArray, FloatArray]:
        """The last scan bundle P (its own heading frame) and its weights."""
        p, w = self._native.last_reference()
        return np.asarray(p), np.asarray(w)


def interpolate_truth(t_s: ArrayLike, truth_t_s: ArrayLike, truth_p: ArrayLike,
                      truth_yaw: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Reference positions and headings at the times `t_s`, linearly interpolated (heading
    unwrapped first)."""
    t = np.asarray(t_s, np.float64)
    tt = np.asarray(truth_t_s, np.float64)
    p = np.asarray(truth_p, np.float64)
    yaw = np.unwrap(np.asarray(truth_yaw, np.float64))
    return np.stack([np.interp(t, tt, p[:, k]) for k in range(3)], axis=1), np.interp(t, tt, yaw)


def pose_errors(t_s: ArrayLike, p: ArrayLike, yaw_rad: ArrayLike, truth_t_s: ArrayLike, truth_p: ArrayLike,
                truth_yaw: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Position errors (N x 3, metres) and signed yaw errors (radians) against a reference."""
    ref_p, ref_yaw = interpolate_truth(t_s, truth_t_s, truth_p, truth_yaw)
    dp = np.asarray(p, np.float64).reshape(-1, np.asarray(p).shape[-1]) - ref_p[:, :np.asarray(p).shape[-1]]
    dyaw = (np.asarray(yaw_rad, np.float64) - ref_yaw + np.pi) % (2 * np.pi) - np.pi
    return dp, dyaw
