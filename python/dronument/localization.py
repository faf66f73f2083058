# SPDX-License-Identifier: BSD-3-Clause
"""Global localization: Monte Carlo localization in 4 DoF (x, y, z, yaw) in a prepared 3-D map,
fed sensor messages one by one or a whole flight (paper, "Monte Carlo Localization")."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Optional, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray
from tqdm.auto import tqdm

from dronument import _core
from dronument.config import build_settings
from dronument.flight import Flight
from dronument.localization_map import LocalizationMap
from dronument.map import OccupancyMap

FloatArray = NDArray[np.float64]
STATUS = ("uninitialized", "searching", "converged", "lost")


@dataclass(frozen=True)
class MotionNoise:
    """1-sigma odometry noise: proportional to the motion plus a random walk in time."""

    xy_per_m: float = 0.10
    yaw_per_rad: float = 0.10
    yaw_per_m: float = 0.03
    z_per_m: float = 0.05
    xy_per_sqrt_s: float = 0.20
    z_per_sqrt_s: float = 0.30
    yaw_per_sqrt_s: float = 0.02


@dataclass(frozen=True)
class FieldModel:
    """Likelihood field p(d) = z_hit exp(-d^2 / 2 sigma^2) + z_rand on the map's distance field;
    endpoints in unknown space beyond `unknown_after_m` count as `p_unknown`."""

    sigma_hit_m: float = 0.15
    z_hit: float = 0.95
    z_rand: float = 0.05
    max_distance_m: float = 1.0
    unknown_after_m: float = 0.3
    p_unknown: float = 0.2
    log_penalty_occupied: float = -12.0
    log_penalty_unknown: float = -2.0


@dataclass(frozen=True)
class BeamModel:
    """Beam model mixture (hit, short, max, random) by ray casting in the map."""

    sigma_hit_m: float = 0.15
    z_hit: float = 0.8
    z_short: float = 0.05
    z_max: float = 0.05
    z_rand: float = 0.1
    lambda_short: float = 0.5


@dataclass(frozen=True)
class MclSettings:
    """The particle filter. `model`: "likelihood_field" (fast default), "beam" (ray casts with
    the fast caster) or "beam_octomap" (the reference, OctoMap castRay)."""

    min_particles: int = 300
    max_particles: int = 100000
    search_min_particles: int = 5000
    kld_epsilon: float = 0.05
    kld_z: float = 2.326
    bin_xy_m: float = 0.5
    bin_z_m: float = 0.5
    bin_yaw_rad: float = 0.1745
    alpha_slow: float = 0.002
    alpha_fast: float = 0.1
    static_injection: int = 40
    injection_cap: float = 0.5
    model: str = "likelihood_field"
    likelihood_exponent: float = 0.5
    min_ess_share: float = 0.2
    search_exponent: float = 0.1
    sigma_search_m: float = 0.6
    resample_threshold: float = 0.5
    beam_max_range_m: float = 25.0
    clearance_m: float = 0.25
    min_height_m: float = 0.2
    max_height_m: float = 12.0
    range_proposal_sigma_m: float = 0.1
    cluster_radius_m: float = 1.0
    cluster_yaw_rad: float = 0.5
    converged_sigma_xy_m: float = 0.3
    converged_sigma_yaw_rad: float = 0.1
    converged_weight: float = 0.7
    converged_updates: int = 10
    min_fit: float = 0.2
    lost_ratio: float = 0.2
    lost_updates: int = 5
    covariance_floor_xy_m: float = 0.02
    covariance_floor_z_m: float = 0.02
    covariance_floor_yaw_rad: float = 0.005
    field: FieldModel = FieldModel()
    beam: BeamModel = BeamModel()
    motion: MotionNoise = MotionNoise()


@dataclass(frozen=True)
class InertialSettings:
    """Inertial navigation (error-state EKF over the averaged IMUs)."""

    gyro_noise_density: float = 2.4e-4
    accel_noise_density: float = 2.0e-3
    gyro_bias_walk: float = 2.0e-5
    accel_bias_walk: float = 3.0e-4
    imu_count: int = 3
    initial_gyro_bias_rps: float = 5.0e-3
    initial_accel_bias_mps2: float = 0.1
    gravity_noise_mps2: float = 0.5
    gravity_gate_mps2: float = 0.1


@dataclass(frozen=True)
class Mount:
    p_body_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class LocalizerSettings:
    """Everything the global localizer needs; defaults match SensorConfig's mounts."""

    mcl: MclSettings = MclSettings()
    inertial: InertialSettings = InertialSettings()
    global_particles: int = 100000
    scan_beams: int = 60
    update_interval_s: float = 0.1
    range_weight: float = 3.0
    lidar_min_range_m: float = 0.15
    lidar_max_range_m: float = 25.0
    range_min_m: float = 0.05
    range_max_m: float = 40.0
    range_median: int = 5
    range_max_age_s: float = 0.1
    feed_back: bool = True
    fix_inflation: float = 4.0
    lidar: Mount = Mount((0.0, 0.0, 0.12))
    range_up: Mount = Mount((0.0, 0.0, 0.10))
    range_down: Mount = Mount((0.0, 0.0, -0.08))

    def native(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "LocalizerSettings":
        return build_settings(cls, settings, "localizer")


@dataclass
class GlobalTrack:
    """MCL estimates over time, map frame: one row per update."""

    t_s: FloatArray
    p_map: FloatArray
    yaw_rad: FloatArray
    covariance: FloatArray  #: N x 4 x 4 over (x, y, z, yaw)
    status: NDArray[np.int32]  #: index into STATUS
    particles: NDArray[np.int32]
    cluster_weight: FloatArray
    w_slow: FloatArray
    w_fast: FloatArray
    extra: dict[str, NDArray[Any]] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t_s)

    def status_names(self) -> list[str]:
        return [STATUS[s] for s in self.status]

    def errors(self, t_s: ArrayLike, p_map: ArrayLike, yaw_rad: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Position error norms (m) and absolute yaw errors (rad) against a reference
        trajectory (times, positions and headings in the map frame), at the estimate times."""
        t = np.asarray(t_s, np.float64)
        i = np.clip(np.searchsorted(t, self.t_s), 0, len(t) - 1)
        dp = self.p_map - np.asarray(p_map, np.float64)[i]
        dyaw = np.abs((self.yaw_rad - np.asarray(yaw_rad, np.float64)[i] + np.pi) % (2 * np.pi) - np.pi)
        return np.linalg.norm(dp, axis=1), dyaw


def _track(d: dict[str, Any]) -> GlobalTrack:
    return GlobalTrack(
        t_s=np.asarray(d["t_s"]), p_map=np.asarray(d["p_map"]), yaw_rad=np.asarray(d["yaw_rad"]),
        covariance=np.asarray(d["covariance"]).reshape(-1, 4, 4), status=np.asarray(d["status"], np.int32),
        particles=np.asarray(d["particles"], np.int32), cluster_weight=np.asarray(d["cluster_weight"]),
        w_slow=np.asarray(d["w_slow"]), w_fast=np.asarray(d["w_fast"]),
        extra={k: np.asarray(d[k]) for k in ("beams", "injected", "exponent", "fit")})


def imu_mean(flight: Flight) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Stamps of the first IMU and the mean gyro and specific force of all IMUs (the others
    interpolated onto those stamps)."""
    if not flight.imu:
        raise ValueError("the flight has no IMU stream: the localizer needs inertial data")
    t = np.asarray(flight.imu[0]["stamp_s"], np.float64)
    gyro = np.zeros((len(t), 3))
    accel = np.zeros((len(t), 3))
    for imu in flight.imu:
        ti = np.asarray(imu["stamp_s"], np.float64)
        g, a = np.asarray(imu["gyro_rps"]), np.asarray(imu["accel_mps2"])
        same = len(ti) == len(t) and np.array_equal(ti, t)
        for k in range(3):
            gyro[:, k] += g[:, k] if same else np.interp(t, ti, g[:, k])
            accel[:, k] += a[:, k] if same else np.interp(t, ti, a[:, k])
    return t, gyro / len(flight.imu), accel / len(flight.imu)


def _octree(map_: Union[LocalizationMap, OccupancyMap]) -> OccupancyMap:
    if isinstance(map_, LocalizationMap):
        return map_.octree
    if isinstance(map_, OccupancyMap):
        return map_
    raise TypeError(f"map must be a LocalizationMap or an OccupancyMap, got {type(map_).__name__}")


class MessageFed:
    """What both localizers share: messages one by one, or a whole flight fed in time order."""

    _native: Any

    def set_initial_pose(self, p_map: ArrayLike, yaw_rad: float, sigma: ArrayLike = (0.2, 0.2, 0.1, 0.05),
                         particles: int = 1000) -> None:
        """Track from a known pose (1-sigma of x, y, z, yaw) instead of searching globally."""
        self._native.set_initial_pose(np.asarray(p_map, np.float64), float(yaw_rad), np.asarray(sigma, np.float64),
                                      int(particles))

    def add_imu(self, t_s: float, gyro_rps: ArrayLike, accel_mps2: ArrayLike) -> None:
        """The mean reading of the IMUs (rad/s, m/s^2, body frame) at `t_s`."""
        self._native.add_imu(float(t_s), np.asarray(gyro_rps, np.float64), np.asarray(accel_mps2, np.float64))

    def add_range(self, t_s: float, up: bool, range_m: float) -> None:
        """A rangefinder reading; NaN or out-of-range readings are invalid."""
        self._native.add_range(float(t_s), bool(up), float(range_m))

    def add_scan(self, t_s: float, range_m: ArrayLike, angle_min_rad: float, angle_increment_rad: float,
                 time_increment_s: float) -> Any:
        """A lidar scan whose first beam is at `t_s`."""
        r = np.asarray(range_m, np.float32).reshape(-1)
        return self._native.add_scan(float(t_s), r.tolist(), float(angle_min_rad), float(angle_increment_rad),
                                     float(time_increment_s))

    def _feed(self, flight: Flight, progress: bool, chunk_s: float) -> None:
        """Every stream of `flight` to the native localizer, in time order, a chunk at a time. The
        motion stream is the IMUs, or the odometry of a flight without IMUs."""
        if len(flight.scan_stamp_s) == 0:
            raise ValueError("the flight has no lidar scans: nothing to localize with")
        if not flight.imu and len(flight.odom_stamp_s):
            t_motion = np.asarray(flight.odom_stamp_s, np.float64)
            pose = np.ascontiguousarray(flight.odom_pose, np.float64)
            if pose.shape != (len(t_motion), 4) or not np.isfinite(pose).all():
                raise ValueError(f"odometry must be N x 4 finite poses (x, y, z, yaw) for N stamps, got {pose.shape}")
            motion = lambda cut: (self._native.run_odometry, (t_motion[cut], pose[cut]))  # noqa: E731
        else:
            t_motion, gyro, accel = imu_mean(flight)
            motion = lambda cut: (self._native.run, (t_motion[cut], gyro[cut], accel[cut]))  # noqa: E731
        t0 = min(t_motion[0], flight.scan_stamp_s[0])
        t1 = max(t_motion[-1], flight.scan_stamp_s[-1])
        edges = np.arange(t0, t1 + chunk_s, chunk_s)
        edges[-1] = np.inf
        bar = tqdm(total=float(t1 - t0), desc="localize", unit="s", disable=not progress,
                   bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}]")
        streams = [t_motion, flight.range_down_stamp_s, flight.range_up_stamp_s, flight.scan_stamp_s]
        for lo, hi in zip(edges[:-1], edges[1:]):
            cut = [(s >= lo) & (s < hi) for s in streams]
            run, head = motion(cut[0])
            run(*head, flight.range_down_stamp_s[cut[1]], flight.range_down_m[cut[1]].astype(np.float64),
                flight.range_up_stamp_s[cut[2]], flight.range_up_m[cut[2]].astype(np.float64),
                flight.scan_stamp_s[cut[3]], np.ascontiguousarray(flight.scan_range_m[cut[3]], np.float32),
                flight.scan_angle_min_rad, flight.scan_angle_increment_rad, flight.scan_time_increment_s)
            bar.update(float(min(hi, t1) - lo))
        bar.close()

    def add_odometry(self, t_s: float, p_odom: ArrayLike, yaw_rad: float) -> None:
        """Odometry instead of IMUs: the vehicle's pose in its own drifting frame at `t_s`."""
        self._native.add_odometry(float(t_s), np.asarray(p_odom, np.float64), float(yaw_rad))


class GlobalLocalizer(MessageFed):
    """Monte Carlo localization driven by IMU dead reckoning, against a prepared map.

    Feed messages in time order (``add_imu``, ``add_range``, ``add_scan``) or a whole flight
    (``run``); read the estimates with ``track()``. Without ``set_initial_pose`` it starts
    globally: particles over the map's free space at flying heights."""

    def __init__(self, map_: Union[LocalizationMap, OccupancyMap],
                 settings: Union[LocalizerSettings, dict[str, Any], None] = None, seed: int = 0):
        if settings is None:
            settings = LocalizerSettings()
        elif isinstance(settings, dict):
            settings = LocalizerSettings.from_dict(settings)
        self.settings = settings
        self.octree = _octree(map_)
        self._native = _core.GlobalLocalizer(self.octree._map, settings.native(), int(seed))

    def add_scan(self, t_s: float, range_m: ArrayLike, angle_min_rad: float, angle_increment_rad: float,
                 time_increment_s: float) -> int:
        """A lidar scan (first beam at `t_s`); returns how many MCL updates it caused."""
        return int(super().add_scan(t_s, range_m, angle_min_rad, angle_increment_rad, time_increment_s))

    def run(self, flight: Flight, progress: bool = True, chunk_s: float = 5.0) -> GlobalTrack:
        """Localize a whole flight (its streams merged in time order) and return the track."""
        self._feed(flight, progress, chunk_s)
        return self.track()

    def track(self) -> GlobalTrack:
        """Every estimate so far."""
        return _track(self._native.estimates(0))

    def particles(self) -> FloatArray:
        """Current particles as rows (x, y, z, yaw, weight), map frame."""
        return np.asarray(self._native.particles())

    def navigator_state(self) -> dict[str, Any]:
        """The inertial navigator's state (its own frame until MCL has converged)."""
        return dict(self._native.navigator_state())


def truth_in_map(flight: Flight, origin_shift_m: ArrayLike = (0.0, 0.0, 0.0)) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Ground-truth times, positions and headings of a simulated flight in a map's frame."""
    q = flight.truth_q_world_body
    yaw = np.arctan2(2 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]), 1 - 2 * (q[:, 1] ** 2 + q[:, 2] ** 2))
    return flight.truth_stamp_s, flight.truth_p_world - np.asarray(origin_shift_m, np.float64), yaw
