# SPDX-License-Identifier: BSD-3-Clause
"""The localization pipeline on real 2-D laser scans (CARMEN logs of heritage interiors and labs).

The logs hold real scans and SLAM-corrected poses, and nothing else. To run the 3-D pipeline on
them unchanged:

- **Split.** The scans are split in two disjoint parts (alternate scans, or the first and the
  second half): the map is built from one part, the other part is localized, so no scan is
  matched against a map built from itself.
- **Map.** The map part's scans, placed at their corrected poses, are extruded into vertical
  walls between a floor and a ceiling plane (:func:`dronument.io.carmen.extrude_survey`) and
  prepared like any survey.
- **Motion.** The logs carry no raw odometry. The vehicle's motion is a smooth interpolating
  spline through the corrected poses of the localized scans, for a level vehicle at a fixed
  height, timed by a nominal speed and turn rate (the logs' own stamps are coarse or missing).
  The localizer dead-reckons with odometry made from that motion with stated noise
  (:class:`OdometryNoise`: a scale error, random-walk noise per metre travelled and a heading
  drift), at 100 Hz, instead of IMUs.
- **Rangefinders.** The up and down rangefinders are simulated against the extrusion of the
  whole log (floor and ceiling planes), never against the localizer's map.
- **Scans.** The real scans are fed as recorded (their beams, ranges, dropouts and clutter),
  each at its pose's time, as instantaneous scans.

The reference is the log's SLAM-corrected poses: not ground truth. Errors are lateral (x, y)
and yaw at the localized scans, from the moment the filter starts (MCL's first convergence from
an unknown start) to the end of the log."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np
from numpy.typing import NDArray

from dronument.eval.reference import Reference
from dronument.io.carmen import CarmenLog, read_carmen, split_scans
from dronument.io.flight import Flight
from dronument.localization.settings import (
    BundleSettings,
    LocalizerSettings,
    MclSettings,
    MotionNoise,
    PipelineSettings,
)
from dronument.localization.status import FusedStatus, LocalStatus
from dronument.map.extrude import extrude_survey
from dronument.map.localization_map import LocalizationMap
from dronument.sim.flight import SensorConfig, simulate_flight
from dronument.sim.trajectory import FlightTrajectory

FloatArray = NDArray[np.float64]
PathLike = Union[str, Path]


@dataclass(frozen=True)
class OdometryNoise:
    """Errors of the odometry made from the corrected poses (1 sigma where random)."""

    scale_error: float = 0.01  #: translation reads 1 % long
    xy_per_sqrt_m: float = 0.02  #: random walk of the position, m per sqrt(m travelled), per axis
    yaw_per_sqrt_m: float = 0.01  #: random walk of the heading, rad per sqrt(m travelled)
    yaw_per_sqrt_rad: float = 0.01  #: random walk of the heading, rad per sqrt(rad turned)
    yaw_drift_rps: float = 0.001  #: a constant heading drift, rad/s
    seed: int = 0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if name != "seed" and not (np.isfinite(value) and value >= 0):
                raise ValueError(f"OdometryNoise.{name} must be finite and >= 0, got {value}")


def noisy_odometry(
    t_s: FloatArray, p_world: FloatArray, yaw_rad: FloatArray, noise: OdometryNoise
) -> FloatArray:
    """Odometry poses (N x 4: x, y, z, yaw in the odometry's own frame, starting at the first
    pose) from true poses: the body-frame increments with the errors of `noise`."""
    rng = np.random.default_rng(noise.seed)
    yaw = np.unwrap(yaw_rad)
    c, s = np.cos(yaw[:-1]), np.sin(yaw[:-1])
    d = np.diff(p_world, axis=0)
    fwd, left = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
    step = np.hypot(fwd, left)
    turn = np.diff(yaw)
    fwd = fwd * (1 + noise.scale_error) + noise.xy_per_sqrt_m * np.sqrt(step) * rng.normal(
        size=len(step)
    )
    left = left * (1 + noise.scale_error) + noise.xy_per_sqrt_m * np.sqrt(step) * rng.normal(
        size=len(step)
    )
    turn = (
        turn
        + noise.yaw_drift_rps * np.diff(t_s)
        + np.sqrt(noise.yaw_per_sqrt_m**2 * step + noise.yaw_per_sqrt_rad**2 * np.abs(turn))
        * rng.normal(size=len(step))
    )
    odo_yaw = yaw[0] + np.r_[0.0, np.cumsum(turn)]
    co, so = np.cos(odo_yaw[:-1]), np.sin(odo_yaw[:-1])
    xy = (
        p_world[0, :2]
        + np.r_[
            np.zeros((1, 2)), np.cumsum(np.c_[co * fwd - so * left, so * fwd + co * left], axis=0)
        ]
    )
    return np.c_[xy, p_world[:, 2], odo_yaw]


@dataclass(frozen=True)
class RealLogSettings:
    """How a 2-D log becomes a 3-D flight and map."""

    split: str = "alternate"  #: "alternate" or "halves"
    localize_part: int = 1  #: which part is localized (the other builds the map)
    floor_z_m: float = 0.0
    ceiling_z_m: float = 3.0
    height_m: float = 1.0  #: the vehicle's body height above the floor
    speed_mps: float = 0.4  #: nominal speed that times the scans
    yaw_rate_rps: float = 0.6  #: nominal turn rate that times the scans
    min_scan_interval_s: float = 0.25
    hold_s: float = (
        0.0  #: optionally still at the first pose before moving, its scan repeated at hold_rate_hz
    )
    hold_rate_hz: float = 10.0
    spacing_m: float = 0.05  #: extrusion spacing
    granularity_m: float = 0.1  #: map voxels
    odometry: OdometryNoise = OdometryNoise()

    def __post_init__(self) -> None:
        if self.split not in ("alternate", "halves"):
            raise ValueError(f"split must be 'alternate' or 'halves', got {self.split!r}")
        if self.localize_part not in (0, 1):
            raise ValueError(f"localize_part must be 0 or 1, got {self.localize_part}")
        if not self.floor_z_m + 0.5 < self.height_m < self.ceiling_z_m - 0.5:
            raise ValueError(
                f"the height {self.height_m} m must lie 0.5 m inside floor {self.floor_z_m} m and "
                f"ceiling {self.ceiling_z_m} m"
            )
        for name in (
            "speed_mps",
            "yaw_rate_rps",
            "min_scan_interval_s",
            "spacing_m",
            "granularity_m",
            "hold_rate_hz",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if not self.hold_s >= 0:
            raise ValueError(f"hold_s must be >= 0, got {self.hold_s}")


MAX_STATIONS = 1024  #: stations map preparation distinguishes

#: A log's scans lie 0.5-1 m apart: each scan is its own bundle (stitching scans by odometry over
#: metres smears them more than the extra points help), sampled at 5 cm (a 180-beam scan keeps
#: its points).
REAL_LOG_PIPELINE = PipelineSettings(bundle=BundleSettings(scans=1, voxel_m=0.05))
#: Odometry, not inertial dead reckoning: MCL's motion noise grows with the distance and the turn;
#: its time-proportional terms (inertial drift) are a tenth of the defaults.
REAL_LOG_MCL = LocalizerSettings(
    mcl=MclSettings(motion=MotionNoise(xy_per_sqrt_s=0.02, yaw_per_sqrt_s=0.005))
)


def scan_times(
    pose: FloatArray, speed_mps: float, yaw_rate_rps: float, min_interval_s: float
) -> FloatArray:
    """Times (s) of successive poses: each step takes the longer of its distance at `speed_mps`
    and its turn at `yaw_rate_rps`, and at least `min_interval_s`."""
    step = np.linalg.norm(np.diff(pose[:, :2], axis=0), axis=1)
    turn = np.abs((np.diff(pose[:, 2]) + np.pi) % (2 * np.pi) - np.pi)
    dt = np.maximum(np.maximum(step / speed_mps, turn / yaw_rate_rps), min_interval_s)
    return np.r_[0.0, np.cumsum(dt)]


def _hermite(
    t_knots: FloatArray, values: FloatArray, t: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A C1 cubic through (t_knots, values) (columns), with Catmull-Rom tangents and zero
    velocity at both ends: value, first and second derivative at `t`."""
    n = len(t_knots)
    m = np.zeros_like(values)
    m[1:-1] = (values[2:] - values[:-2]) / (t_knots[2:] - t_knots[:-2])[:, None]
    k = np.clip(np.searchsorted(t_knots, t, side="right") - 1, 0, n - 2)
    h = (t_knots[k + 1] - t_knots[k])[:, None]
    s = ((t - t_knots[k])[:, None]) / h
    p0, p1, m0, m1 = values[k], values[k + 1], m[k] * h, m[k + 1] * h
    s2, s3 = s * s, s * s * s
    value = (
        (2 * s3 - 3 * s2 + 1) * p0
        + (s3 - 2 * s2 + s) * m0
        + (-2 * s3 + 3 * s2) * p1
        + (s3 - s2) * m1
    )
    d1 = (
        (6 * s2 - 6 * s) * p0
        + (3 * s2 - 4 * s + 1) * m0
        + (-6 * s2 + 6 * s) * p1
        + (3 * s2 - 2 * s) * m1
    ) / h
    d2 = ((12 * s - 6) * p0 + (6 * s - 4) * m0 + (-12 * s + 6) * p1 + (6 * s - 2) * m1) / (h * h)
    return value, d1, d2


def pose_trajectory(
    t_knots: FloatArray,
    pose: FloatArray,
    height_m: float,
    rate_hz: float = 100.0,
    hold_s: float = 2.0,
) -> FlightTrajectory:
    """A smooth trajectory of a level vehicle (a ground robot's laser stays horizontal) through
    planar poses (x, y, yaw) at their times, at a fixed height, held still for `hold_s` before the
    first pose and after the last."""
    yaw = np.unwrap(pose[:, 2])
    knots = np.r_[t_knots[0] - hold_s, t_knots, t_knots[-1] + hold_s]
    values = np.c_[pose[:, :2], yaw]
    values = np.r_[values[:1], values, values[-1:]]
    t = np.arange(knots[0], knots[-1], 1.0 / rate_hz)
    value, d1, d2 = _hermite(knots, values, t)
    z = np.full((len(t), 1), float(height_m))
    zero = np.zeros((len(t), 1))
    return FlightTrajectory(
        t,
        np.c_[value[:, :2], z],
        np.c_[d1[:, :2], zero],
        np.c_[d2[:, :2], zero],
        value[:, 2],
        level=True,
    )


def log_world_map(
    log: CarmenLog, indices, settings: RealLogSettings, progress: bool = False
) -> LocalizationMap:
    """The localization map of the scans `indices`, extruded and prepared."""
    from dronument.map.prepare import PrepareParams, prepare_map

    cloud = extrude_survey(
        log,
        indices,
        floor_z_m=settings.floor_z_m,
        ceiling_z_m=settings.ceiling_z_m,
        spacing_m=settings.spacing_m,
    )
    stations = len(cloud.station_origins_m)
    if stations > MAX_STATIONS:
        # Map preparation takes at most MAX_STATIONS stations: runs of consecutive scans (a few
        # centimetres apart in a dense log) share one, at the run's middle scan.
        run = -(-stations // MAX_STATIONS)
        middle = np.minimum(np.arange(0, stations, run) + run // 2, stations - 1)
        cloud = replace(
            cloud,
            station=np.where(cloud.station >= 0, cloud.station // run, cloud.station).astype(
                np.int32
            ),
            station_origins_m=cloud.station_origins_m[middle],
        )
    return prepare_map(
        [cloud],
        PrepareParams(granularity_m=settings.granularity_m, origin_shift="none"),
        progress=progress,
    )


def real_scan_flight(
    log: CarmenLog,
    indices,
    world_map: LocalizationMap,
    settings: RealLogSettings,
    sensors: SensorConfig = SensorConfig(),
    seed: int = 0,
) -> Flight:
    """The localized part of a log as a flight: its real scans at their poses' times, odometry
    along a spline through the corrected poses, rangefinders against `world_map`; truth = the
    spline."""
    from dronument.sim.world import World

    idx = np.asarray(indices)
    t_all = scan_times(
        log.pose, settings.speed_mps, settings.yaw_rate_rps, settings.min_scan_interval_s
    )
    t_scan, pose = t_all[idx], log.pose[idx]
    trajectory = pose_trajectory(t_scan, pose, settings.height_m, hold_s=settings.hold_s + 1.0)
    world = World.from_map(world_map.octree, f"extruded {Path(log.source).name}")
    flight = simulate_flight(
        world, trajectory, sensors=sensors, seed=seed, name=Path(log.source).name
    )
    # Still at the first pose, a lidar sees the same scene scan after scan: the first real scan
    # stands for them (the last second of the hold has IMU data only).
    held = (
        t_scan[0]
        - settings.hold_s
        - 1.0
        + np.arange(int(settings.hold_s * settings.hold_rate_hz)) / settings.hold_rate_hz
    )
    stamps = np.r_[held, t_scan]
    ranges = np.r_[np.repeat(log.range_m[idx[:1]], len(held), axis=0), log.range_m[idx]].astype(
        np.float32
    )
    truth_yaw = np.arctan2(
        2 * (flight.truth_q_world_body[:, 3] * flight.truth_q_world_body[:, 2]),
        1 - 2 * flight.truth_q_world_body[:, 2] ** 2,
    )  # level: a rotation about z
    odometry = noisy_odometry(
        flight.truth_stamp_s,
        flight.truth_p_world,
        truth_yaw,
        replace(settings.odometry, seed=settings.odometry.seed + seed),
    )
    return replace(
        flight,
        imu=[],
        odom_stamp_s=flight.truth_stamp_s.copy(),
        odom_pose=odometry,
        scan_stamp_s=np.round(stamps * 1e9) / 1e9,
        scan_range_m=ranges,
        scan_angle_min_rad=float(log.angle_min_rad),
        scan_angle_increment_rad=float(log.angle_increment_rad),
        scan_time_increment_s=0.0,
        meta={**flight.meta, "real_scans": True, "log": log.source, "scan_indices": idx.tolist()},
    )


@dataclass
class RealLogRun:
    name: str
    scans_map: int
    scans_localized: int
    duration_s: float
    converged_after_scans: Optional[int]
    converged_after_s: Optional[float]
    rmse_lateral_m: float
    rmse_yaw_deg: float
    max_lateral_error_m: float
    max_yaw_error_deg: float
    median_lateral_error_m: float
    scans_over_0p3_m: int  #: localized scans after convergence with a lateral error above 0.3 m
    icp_accepted_share: float
    realtime_factor: float
    settings: dict[str, Any] = field(default_factory=dict)
    t_s: FloatArray = field(default_factory=lambda: np.zeros(0), repr=False)
    lateral_error_m: FloatArray = field(default_factory=lambda: np.zeros(0), repr=False)
    yaw_error_rad: FloatArray = field(default_factory=lambda: np.zeros(0), repr=False)

    def row(self) -> dict[str, Any]:
        return {
            k: v
            for k, v in asdict(self).items()
            if k not in ("t_s", "lateral_error_m", "yaw_error_rad")
        }


def localize_log(
    log: Union[CarmenLog, PathLike],
    settings: RealLogSettings = RealLogSettings(),
    seed: int = 0,
    pipeline: Any = None,
    global_settings: Any = None,
    progress: bool = False,
    maps: Optional[tuple[LocalizationMap, LocalizationMap]] = None,
) -> tuple[RealLogRun, Any, Flight]:
    """Localize one part of a real log from an unknown start in a map built from the other part;
    errors against the corrected poses at the localized scans. Returns (summary, pipeline
    result, flight). `pipeline` and `global_settings` default to REAL_LOG_PIPELINE and
    REAL_LOG_MCL. `maps` = (localizer's map, rangefinders' world map) skips building them."""
    from dronument.localization.pipeline import Localizer

    if pipeline is None:
        pipeline = REAL_LOG_PIPELINE
    if global_settings is None:
        global_settings = REAL_LOG_MCL
    if not isinstance(log, CarmenLog):
        log = read_carmen(log)
    parts = split_scans(log, settings.split)
    loc_idx, map_idx = parts[settings.localize_part], parts[1 - settings.localize_part]
    if maps is None:
        maps = (
            log_world_map(log, map_idx, settings, progress),
            log_world_map(log, None, settings, progress),
        )
    lmap, world_map = maps
    flight = real_scan_flight(log, loc_idx, world_map, settings, seed=seed)
    t0 = time.perf_counter()
    localizer = Localizer(lmap, pipeline, global_settings, seed=seed)
    result = localizer.run(flight, progress=progress)
    seconds = time.perf_counter() - t0
    fused = result.fused
    live = fused.status != FusedStatus.UNINITIALIZED
    t_scan = flight.scan_stamp_s[-len(loc_idx) :]  # the real scans, after the held ones
    judged = t_scan >= (fused.t_s[live][0] if live.any() else np.inf)
    name = Path(log.source).name.split("-corrected")[0].split(".")[0]
    if not judged.any():
        return (
            RealLogRun(
                name,
                len(map_idx),
                len(loc_idx),
                flight.duration_s,
                None,
                None,
                *([float("nan")] * 5),
                0,
                0.0,
                flight.duration_s / seconds,
                asdict(settings),
            ),
            result,
            flight,
        )
    # The fused state just after each scan has been taken in, against the reference motion (the
    # spline through the corrected poses) at that time: a few millimetres past the scan's pose.
    t_f, p_f, yaw_f = fused.t_s[live], fused.p_map[live], fused.yaw_rad[live]
    k = np.minimum(np.searchsorted(t_f, t_scan[judged], side="right"), len(t_f) - 1)
    t = t_f[k]
    ref = Reference.from_flight(flight)
    _, dp, dyaw = ref.errors(t, p_f[k, :2], yaw_f[k])
    lateral = np.linalg.norm(dp, axis=1)
    dyaw = np.abs(dyaw)
    first = int(np.argmax(judged))
    run = RealLogRun(
        name=name,
        scans_map=len(map_idx),
        scans_localized=len(loc_idx),
        duration_s=flight.duration_s,
        converged_after_scans=first,
        converged_after_s=float(t[0] - t_scan[0]),
        rmse_lateral_m=float(np.sqrt(np.mean(lateral**2))),
        rmse_yaw_deg=float(np.degrees(np.sqrt(np.mean(dyaw**2)))),
        max_lateral_error_m=float(lateral.max()),
        max_yaw_error_deg=float(np.degrees(dyaw.max())),
        median_lateral_error_m=float(np.median(lateral)),
        scans_over_0p3_m=int(np.sum(lateral > 0.3)),
        icp_accepted_share=float(np.mean(result.local.status == LocalStatus.OK))
        if len(result.local)
        else 0.0,
        realtime_factor=flight.duration_s / seconds,
        settings=asdict(settings),
        t_s=t,
        lateral_error_m=lateral,
        yaw_error_rad=dyaw,
    )
    return run, result, flight


def table_markdown(runs: list[RealLogRun]) -> str:
    """One row per log: convergence, lateral and yaw RMSE, maxima, against the corrected poses."""
    lines = [
        "| log | map / localized scans | converged after | lateral RMSE [m] | yaw RMSE [deg] | "
        "max lateral [m] | max yaw [deg] | scans > 0.3 m | ICP accepted | real time |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in runs:
        if r.converged_after_scans is None:
            lines.append(
                f"| {r.name} | {r.scans_map} / {r.scans_localized} | never | - | - | - | - | - | - "
                f"| {r.realtime_factor:.0f}x |"
            )
            continue
        lines.append(
            f"| {r.name} | {r.scans_map} / {r.scans_localized} | {r.converged_after_scans} scans "
            f"({r.converged_after_s:.0f} s) | {r.rmse_lateral_m:.3f} | {r.rmse_yaw_deg:.2f} | "
            f"{r.max_lateral_error_m:.3f} | {r.max_yaw_error_deg:.2f} | {r.scans_over_0p3_m} | "
            f"{r.icp_accepted_share:.0%} | {r.realtime_factor:.0f}x |"
        )
    return "\n".join(lines)


def run_figure(lmap: LocalizationMap, run: RealLogRun, result, flight: Flight, title: str = ""):
    """The corrected path and the fused one over the map's top view; lateral and yaw errors at
    the localized scans."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from dronument.eval.plotting import top_view

    fig, (ax, ax_e) = plt.subplots(
        2, 1, figsize=(11, 11), constrained_layout=True, gridspec_kw={"height_ratios": [2.2, 1]}
    )
    top_view(ax, lmap.octree, float(flight.truth_p_world[0, 2]))
    ax.plot(
        flight.truth_p_world[:, 0],
        flight.truth_p_world[:, 1],
        c="k",
        lw=2.5,
        alpha=0.35,
        label="corrected poses",
    )
    live = result.fused.status != FusedStatus.UNINITIALIZED
    ax.plot(
        result.fused.p_map[live, 0], result.fused.p_map[live, 1], c="tab:red", lw=0.8, label="fused"
    )
    ax.set_title(
        f"{run.name}: map from {run.scans_map} scans, {run.scans_localized} other scans localized"
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    if len(run.t_s):
        t = run.t_s - flight.scan_stamp_s[0]
        ax_e.plot(
            t, run.lateral_error_m, ".-", c="tab:red", ms=3, lw=0.6, label="lateral error [m]"
        )
        ax_e.set_ylabel("lateral error [m]")
        ax_y = ax_e.twinx()
        ax_y.plot(t, np.degrees(run.yaw_error_rad), c="tab:gray", lw=0.6, label="yaw error [deg]")
        ax_y.set_ylabel("absolute yaw error [deg]")
        ax_e.set_xlabel("time [s] (scans timed at the nominal speed)")
        ax_e.grid(True, alpha=0.3)
        ax_e.set_title(
            "against the corrected poses (not ground truth): lateral RMSE "
            f"{run.rmse_lateral_m:.3f} m, yaw RMSE {run.rmse_yaw_deg:.2f} deg"
        )
    if title:
        fig.suptitle(title)
    return fig
