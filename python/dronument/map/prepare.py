# SPDX-License-Identifier: BSD-3-Clause
"""Map preparation (paper, "Global Map"): from a terrestrial laser survey to a localization map.

The chain: read and register every input; shift georeferenced coordinates to a local origin;
average per scanner station into fine voxels; median filter; statistical outlier removal;
uniform sampling to the map granularity; RANSAC ground plane on the undermost points; ground
injection where the floor has holes; octree of occupied voxels with free space carved along
the beams from each station (shadows stay unknown).
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np
from tqdm.auto import tqdm

from dronument import _core
from dronument.io import read_cloud
from dronument.io.cloud import Cloud
from dronument.map.localization_map import LocalizationMap
from dronument.map.occupancy import OccupancyMap

Source = Union[str, Path, Cloud]
GEOREFERENCED_M = 1.0e4  #: coordinates beyond this are shifted to a local origin (float32 safety)


@dataclass(frozen=True)
class PrepareParams:
    """Parameters of map preparation; defaults follow the paper (10 cm map)."""

    granularity_m: float = 0.10
    presample_m: Optional[float] = (
        None  #: fine voxel averaging before filtering (default granularity / 2)
    )
    median_k: int = 8
    outlier_k: int = 8
    outlier_std: float = 2.0
    ground_injection: bool = True
    ground_band_m: float = 0.5
    ground_inlier_m: Optional[float] = None  #: default granularity / 2
    ground_max_tilt_deg: float = 10.0
    max_beam_m: float = 150.0  #: beams longer than this carve no free space
    origin_shift: Union[str, Sequence[float]] = "auto"  #: "auto", "none" or an explicit (x, y, z)

    def __post_init__(self) -> None:
        for name in ("median_k", "outlier_k"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ValueError(f"{name} must be a whole number, got {value!r}")
        for name in (
            "granularity_m",
            "outlier_std",
            "ground_band_m",
            "ground_max_tilt_deg",
            "max_beam_m",
            "presample_m",
            "ground_inlier_m",
        ):
            value = getattr(self, name)
            if value is None and name in ("presample_m", "ground_inlier_m"):
                continue
            if isinstance(value, bool) or not isinstance(
                value, (int, float, np.floating, np.integer)
            ):
                raise ValueError(f"{name} must be a number, got {value!r}")
            unbounded = name in ("outlier_std", "max_beam_m")  # inf: no outlier removal, no cap
            if np.isnan(value) or value <= 0 or (np.isinf(value) and not unbounded):
                raise ValueError(f"{name} must be a positive finite number, got {value!r}")
        if self.presample_m is not None and not 0 < self.presample_m <= self.granularity_m:
            raise ValueError("presample_m must lie in (0, granularity_m]")
        if self.median_k < 2 or self.outlier_k < 2:
            raise ValueError("median_k and outlier_k must be at least 2")


def _describe(source: Source, cloud: Cloud) -> dict:
    if isinstance(source, Cloud):
        return {"name": cloud.source or "in-memory cloud", "points": len(cloud)}
    path = Path(source)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return {
        "name": str(path),
        "sha256": digest,
        "points": len(cloud),
        "stations": len(cloud.station_origins_m),
    }


def _origin_shift(points: np.ndarray, setting: Union[str, Sequence[float]]) -> np.ndarray:
    if isinstance(setting, str):
        if setting == "none":
            return np.zeros(3)
        if setting != "auto":
            raise ValueError(f"origin_shift must be 'auto', 'none' or (x, y, z), got {setting!r}")
        if np.abs(points).max() <= GEOREFERENCED_M:
            return np.zeros(3)
        return np.round(np.median(points, axis=0), 0)
    shift = np.asarray(setting, np.float64).reshape(-1)
    if shift.shape != (3,) or not np.isfinite(shift).all():
        raise ValueError(f"origin_shift must be three finite numbers, got {setting!r}")
    return shift


def prepare_map(
    sources: Sequence[Source], params: PrepareParams = PrepareParams(), progress: bool = True
) -> LocalizationMap:
    """Prepare a localization map from survey files or clouds (all in one registered frame)."""
    if isinstance(sources, (str, Path, Cloud)):
        sources = [sources]
    if not sources:
        raise ValueError("no survey given: pass at least one file or cloud")
    steps = tqdm(total=8, desc="prepare map", unit="step", disable=not progress)
    timings: dict[str, float] = {}

    def step(name: str, t0: float) -> float:
        timings[name] = round(time.perf_counter() - t0, 3)
        steps.set_postfix_str(name)
        steps.update()
        return time.perf_counter()

    t = time.perf_counter()
    clouds = [s if isinstance(s, Cloud) else read_cloud(s) for s in sources]
    described = [_describe(s, c) for s, c in zip(sources, clouds)]
    cloud = Cloud.concatenate(clouds)
    if len(cloud) < 100:
        raise ValueError(f"the survey has only {len(cloud)} points: too few to prepare a map")
    t = step("read", t)

    shift = _origin_shift(cloud.points, params.origin_shift)
    cloud = cloud.shifted(shift)
    g = params.granularity_m
    fine_m = params.presample_m or g / 2.0
    if len(cloud):
        span_m = float(np.max(np.ptp(cloud.points, axis=0)))
        reach_m = 65535 * fine_m  # voxel keys of 16 bits per axis
        if span_m > reach_m:
            raise ValueError(
                f"the survey spans {span_m:.1f} m, more than a map of granularity_m {g:g} m can "
                f"address ({reach_m:.1f} m): crop the survey to the building or use a coarser "
                "granularity_m"
            )
    labels = np.where(cloud.station >= 0, cloud.station, len(cloud.station_origins_m)).astype(
        np.int32
    )
    fine, fine_labels = _core.voxel_average(cloud.points, labels, fine_m)
    t = step("voxel average", t)

    k = max(params.median_k, params.outlier_k)
    smooth, inlier = _core.median_and_outliers(fine, k, params.outlier_std)
    fine, fine_labels = smooth[inlier], fine_labels[inlier]
    t = step("median filter and outlier removal", t)

    kept = _core.uniform_sample(fine, g)
    points = fine[kept]
    t = step("uniform sampling", t)

    ground_params = _core.GroundFitParams()
    ground_params.band_m = params.ground_band_m
    ground_params.inlier_m = params.ground_inlier_m or g / 2.0
    ground_params.max_tilt_deg = params.ground_max_tilt_deg
    fit = _core.fit_ground_plane(points, ground_params)
    normal, offset = np.asarray(fit["normal"]), float(fit["offset"])
    t = step("ground plane", t)

    ground = (
        _core.ground_fill(points, normal, offset, g, g)
        if params.ground_injection
        else np.zeros((0, 3))
    )
    t = step("ground injection", t)

    stations = np.where(fine_labels < len(cloud.station_origins_m), fine_labels, -1).astype(
        np.int32
    )
    survey_points = np.concatenate([fine, ground])
    survey_stations = np.concatenate([stations, np.full(len(ground), -1, np.int32)])
    origins = cloud.station_origins_m if len(cloud.station_origins_m) else np.zeros((0, 3))
    octree = OccupancyMap(
        _native=_core.integrate_survey(
            survey_points, survey_stations, origins, g, params.max_beam_m
        )
    )
    t = step("octree", t)
    octree.prepare_fast_queries()
    t = step("ray caster", t)
    steps.close()

    return LocalizationMap(
        octree=octree,
        points_m=np.concatenate([points, ground]),
        ground_mask=np.concatenate([np.zeros(len(points), bool), np.ones(len(ground), bool)]),
        ground_normal=normal,
        ground_offset_m=offset,
        granularity_m=g,
        origin_shift_m=shift,
        sources=described,
        params={k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(params).items()},
        stats={
            "raw_points": int(len(cloud)),
            "fine_points": int(len(fine)),
            "map_points": int(len(points)),
            "ground_points": int(len(ground)),
            "ground_inliers": int(fit["inliers"]),
            "ground_rms_m": float(fit["rms_m"]),
            "seconds": timings,
        },
    )
