# SPDX-License-Identifier: BSD-3-Clause
"""Simulated flights: every sensor stream of a trajectory flown through a world, with the
world effects the paper names (people below, dust, glass, thin ropes, moved furniture)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Optional

import numpy as np
from numpy.typing import NDArray

from dronument import _core
from dronument.trajectory import FlightTrajectory
from dronument.world import World

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SensorConfig:
    """Sensor models and mounts; defaults follow the paper's hardware (RPLIDAR A3, LIDAR-Lite v3,
    3 IMUs at 100 Hz, a small front depth image)."""

    lidar_rate_hz: float = 20.0
    lidar_beams: int = 800
    lidar_min_range_m: float = 0.15
    lidar_max_range_m: float = 25.0
    lidar_noise_fraction: float = 0.01
    lidar_dropout_probability: float = 0.002
    lidar_p_body_m: tuple[float, float, float] = (0.0, 0.0, 0.12)
    lidar_rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    range_rate_hz: float = 100.0
    range_min_range_m: float = 0.05
    range_max_range_m: float = 40.0
    range_noise_m: float = 0.025
    range_down_p_body_m: tuple[float, float, float] = (0.0, 0.0, -0.08)
    range_up_p_body_m: tuple[float, float, float] = (0.0, 0.0, 0.10)
    imu_count: int = 3
    imu_rate_hz: float = 100.0
    imu_gyro_noise_density: float = 2.4e-4
    imu_accel_noise_density: float = 2.0e-3
    imu_gyro_bias_walk: float = 2.0e-5
    imu_accel_bias_walk: float = 3.0e-4
    imu_misalignment_rad: float = 0.005
    depth_rate_hz: float = 3.0  #: 0 disables the depth camera
    depth_width: int = 64  #: 1.4 deg per pixel: a 2 cm rope shows within about 0.8 m
    depth_height: int = 48
    depth_max_range_m: float = 10.0
    ground_truth_rate_hz: float = 100.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                if not np.isfinite(value) or value < 0:
                    raise ValueError(f"SensorConfig.{name} must be a finite non-negative number, got {value}")
        for name in ("lidar_rate_hz", "lidar_beams", "range_rate_hz", "imu_rate_hz", "ground_truth_rate_hz",
                     "lidar_max_range_m", "range_max_range_m"):
            if getattr(self, name) <= 0:
                raise ValueError(f"SensorConfig.{name} must be positive, got {getattr(self, name)}")

    def native(self) -> dict[str, Any]:
        return {k: (np.asarray(v, np.float64) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "SensorConfig":
        """Defaults overridden by `settings`; an unknown sensor setting is an error naming it."""
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(settings) - known)
        if unknown:
            raise ValueError(f"unknown sensor setting(s) {unknown}; known: {sorted(known)}")
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in settings.items()})


@dataclass(frozen=True)
class WorldEffects:
    """What the survey did not see. `walkers`: rows (from x y z, to x y z, speed, radius, height)
    of people walking back and forth; `dust_probability`: per beam, an early return;
    `moved_labels`: furniture (by label) displaced by `moved_offset_m` since the survey."""

    walkers: tuple[tuple[float, ...], ...] = ()
    dust_probability: float = 0.0
    moved_labels: tuple[str, ...] = ()
    moved_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def apply(self, world: World) -> World:
        """The world as flown: with the moved furniture displaced."""
        if not self.moved_labels:
            return world
        offset = np.asarray(self.moved_offset_m, np.float64)
        prims = [p.moved(offset) if p.label in self.moved_labels else p for p in world.primitives]
        return World(prims, world.name + " (furniture moved)")

    def walker_array(self) -> FloatArray:
        rows = np.asarray(self.walkers, np.float64).reshape(-1, 9)
        if not np.isfinite(rows).all():
            raise ValueError("walkers must be finite rows of 9 numbers")
        return rows


@dataclass
class Flight:
    """All streams of one flight (simulated or recorded), one array per quantity, times in s."""

    scan_stamp_s: FloatArray
    scan_range_m: NDArray[np.float32]  #: scans x beams; +inf no return, NaN invalid
    scan_angle_min_rad: float
    scan_angle_increment_rad: float
    scan_time_increment_s: float
    range_down_stamp_s: FloatArray
    range_down_m: NDArray[np.float32]  #: NaN invalid
    range_up_stamp_s: FloatArray
    range_up_m: NDArray[np.float32]
    imu: list[dict[str, FloatArray]]  #: per IMU: stamp_s, gyro_rps, accel_mps2 (and true biases if simulated)
    depth_stamp_s: FloatArray
    depth_m: NDArray[np.float32]  #: images x (height * width)
    depth_shape: tuple[int, int]
    truth_stamp_s: FloatArray
    truth_p_world: FloatArray
    truth_v_world: FloatArray
    truth_q_world_body: FloatArray  #: quaternions x y z w
    truth_omega_body: FloatArray
    meta: dict[str, Any] = field(default_factory=dict)
    #: Odometry instead of IMUs (a level vehicle): stamps, and poses x, y, z, yaw in its own frame.
    odom_stamp_s: FloatArray = field(default_factory=lambda: np.zeros(0))
    odom_pose: FloatArray = field(default_factory=lambda: np.zeros((0, 4)))

    @property
    def duration_s(self) -> float:
        return float(self.truth_stamp_s[-1] - self.truth_stamp_s[0]) if len(self.truth_stamp_s) else 0.0


def _ns(t: FloatArray) -> FloatArray:
    """Times rounded to whole nanoseconds, as a log stores them (so logs round-trip exactly)."""
    return np.round(np.asarray(t, np.float64) * 1e9).astype(np.int64) / 1e9


def _quaternions(R_rows: FloatArray) -> FloatArray:
    """x y z w quaternions of N row-major rotation matrices (N x 9)."""
    R = R_rows.reshape(-1, 3, 3)
    w = np.sqrt(np.maximum(0.0, 1.0 + R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2])) / 2
    x = np.sqrt(np.maximum(0.0, 1.0 + R[:, 0, 0] - R[:, 1, 1] - R[:, 2, 2])) / 2
    y = np.sqrt(np.maximum(0.0, 1.0 - R[:, 0, 0] + R[:, 1, 1] - R[:, 2, 2])) / 2
    z = np.sqrt(np.maximum(0.0, 1.0 - R[:, 0, 0] - R[:, 1, 1] + R[:, 2, 2])) / 2
    x = np.copysign(x, R[:, 2, 1] - R[:, 1, 2])
    y = np.copysign(y, R[:, 0, 2] - R[:, 2, 0])
    z = np.copysign(z, R[:, 1, 0] - R[:, 0, 1])
    q = np.stack([x, y, z, w], axis=1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def simulate_flight(
    world: World,
    trajectory: FlightTrajectory,
    sensors: SensorConfig = SensorConfig(),
    effects: WorldEffects = WorldEffects(),
    seed: int = 0,
    name: str = "flight",
) -> Flight:
    """Fly `trajectory` through `world` (changed by `effects`) and record every stream.
    The same inputs and seed give identical streams."""
    flown = effects.apply(world)
    native = trajectory.native()
    t0, t1 = float(trajectory.t_s[0]), float(trajectory.t_s[-1])
    out = _core.simulate_sensors(flown._world, native, t0, t1, int(seed), sensors.native(), effects.walker_array(),
                                 float(effects.dust_probability))
    truth_t = np.arange(t0, t1, 1.0 / sensors.ground_truth_rate_hz)
    p, v, R, omega = native.states(truth_t)
    imus = [{k: (_ns(val) if k == "stamp_s" else np.asarray(val)) for k, val in d.items()} for d in out["imu"]]
    return Flight(
        scan_stamp_s=_ns(out["scan_stamp_s"]), scan_range_m=np.asarray(out["scan_range_m"]),
        scan_angle_min_rad=float(out["scan_angle_min_rad"]), scan_angle_increment_rad=float(out["scan_angle_increment_rad"]),
        scan_time_increment_s=float(out["scan_time_increment_s"]),
        range_down_stamp_s=_ns(out["range_down_stamp_s"]),
        range_down_m=np.asarray(out["range_down_m"], np.float32),  # as a sensor_msgs/Range carries it
        range_up_stamp_s=_ns(out["range_up_stamp_s"]), range_up_m=np.asarray(out["range_up_m"], np.float32),
        imu=imus, depth_stamp_s=_ns(out["depth_stamp_s"]), depth_m=np.asarray(out["depth_m"]),
        depth_shape=(sensors.depth_height, sensors.depth_width),
        truth_stamp_s=_ns(truth_t), truth_p_world=np.asarray(p), truth_v_world=np.asarray(v),
        truth_q_world_body=_quaternions(np.asarray(R)), truth_omega_body=np.asarray(omega),
        meta={"name": name, "world": flown.name, "seed": int(seed), "sensors": asdict(sensors),
              "effects": asdict(effects), "simulated": True},
    )
