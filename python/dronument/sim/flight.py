# SPDX-License-Identifier: BSD-3-Clause
"""Simulated flights: every sensor stream of a trajectory flown through a world, with the
world effects the paper names (people below, dust, glass, thin ropes, moved furniture)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, is_dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dronument import _core
from dronument.core.settings import Mount, build_settings, to_native
from dronument.io.flight import Flight
from dronument.sim.trajectory import FlightTrajectory
from dronument.sim.world import World

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LidarSettings:
    """The horizontal 2-D lidar (RPLIDAR A3 class): one revolution per scan, every beam at its
    own time."""

    rate_hz: float = 20.0
    beams: int = 800
    min_range_m: float = 0.15
    max_range_m: float = 25.0
    noise_fraction: float = 0.01  #: 1-sigma range noise as a fraction of the range
    dropout_probability: float = 0.002
    mount: Mount = Mount((0.0, 0.0, 0.12))


@dataclass(frozen=True)
class RangefinderSettings:
    """A single-beam rangefinder (LIDAR-Lite v3 class) along -z of the body, or +z when `up`."""

    rate_hz: float = 100.0
    min_range_m: float = 0.05
    max_range_m: float = 40.0
    noise_m: float = 0.025
    up: bool = False
    mount: Mount = Mount((0.0, 0.0, -0.08))


@dataclass(frozen=True)
class ImuSettings:
    """One IMU model (each of the vehicle's IMUs draws its own noise, biases and misalignment)."""

    rate_hz: float = 100.0
    gyro_noise_density: float = 2.4e-4  #: rad/s/sqrt(Hz)
    accel_noise_density: float = 2.0e-3  #: m/s^2/sqrt(Hz)
    gyro_bias_walk: float = 2.0e-5  #: rad/s^2/sqrt(Hz)
    accel_bias_walk: float = 3.0e-4  #: m/s^3/sqrt(Hz)
    gyro_bias_initial: float = 2.0e-3  #: 1-sigma turn-on bias, rad/s
    accel_bias_initial: float = 5.0e-2  #: m/s^2
    misalignment_rad: float = 0.005  #: 1-sigma of the fixed mounting error per axis


@dataclass(frozen=True)
class DepthCameraSettings:
    """The front depth camera; `rate_hz` 0 disables it. 64 x 48 pixels over 87 x 58 degrees is
    1.4 degrees per pixel: a 2 cm rope shows within about 0.8 m."""

    rate_hz: float = 3.0
    width: int = 64
    height: int = 48
    hfov_rad: float = 87.0 * math.pi / 180.0
    vfov_rad: float = 58.0 * math.pi / 180.0
    min_range_m: float = 0.2
    max_range_m: float = 10.0
    noise_fraction: float = 0.005
    mount: Mount = Mount((0.15, 0.0, 0.0))


#: Settings that must be positive (the others finite and non-negative).
_POSITIVE = (
    "lidar.rate_hz",
    "lidar.beams",
    "lidar.max_range_m",
    "range_down.rate_hz",
    "range_down.max_range_m",
    "range_up.rate_hz",
    "range_up.max_range_m",
    "imu.rate_hz",
    "ground_truth_rate_hz",
)


@dataclass(frozen=True)
class SensorConfig:
    """Sensor models and mounts; defaults follow the paper's hardware (RPLIDAR A3, LIDAR-Lite v3,
    3 IMUs at 100 Hz, a small front depth image). Mirrors the C++ SensorSuiteParams."""

    lidar: LidarSettings = LidarSettings()
    range_down: RangefinderSettings = RangefinderSettings()
    range_up: RangefinderSettings = RangefinderSettings(up=True, mount=Mount((0.0, 0.0, 0.10)))
    imu_count: int = 3
    imu: ImuSettings = ImuSettings()
    depth: DepthCameraSettings = DepthCameraSettings()
    ground_truth_rate_hz: float = field(default=100.0, metadata={"native": False})

    def __post_init__(self) -> None:
        for name, value in _numbers(self):
            if not np.isfinite(value) or value < 0:
                raise ValueError(
                    f"SensorConfig.{name} must be a finite non-negative number, got {value}"
                )
            if name in _POSITIVE and value <= 0:
                raise ValueError(f"SensorConfig.{name} must be positive, got {value}")

    def native(self) -> _core.SensorSuiteParams:
        """The C++ params struct."""
        return to_native(self, _core.SensorSuiteParams())

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "SensorConfig":
        """Defaults overridden by `settings`; an unknown sensor setting is an error naming it."""
        return build_settings(cls, settings, "sensors")


def _numbers(settings: Any, prefix: str = "") -> list[tuple[str, float]]:
    """(dotted name, value) of every scalar number of a settings dataclass (mounts excluded)."""
    out = []
    for f in fields(settings):
        value = getattr(settings, f.name)
        if isinstance(value, Mount):
            continue
        if is_dataclass(value):
            out += _numbers(value, f"{prefix}{f.name}.")
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            out.append((prefix + f.name, value))
    return out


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


def round_to_ns(t: FloatArray) -> FloatArray:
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
    out = _core.simulate_sensors(
        flown._world,
        native,
        t0,
        t1,
        int(seed),
        sensors.native(),
        effects.walker_array(),
        float(effects.dust_probability),
    )
    truth_t = np.arange(t0, t1, 1.0 / sensors.ground_truth_rate_hz)
    p, v, R, omega = native.states(truth_t)
    imus = [
        {k: (round_to_ns(val) if k == "stamp_s" else np.asarray(val)) for k, val in d.items()}
        for d in out["imu"]
    ]
    return Flight(
        scan_stamp_s=round_to_ns(out["scan_stamp_s"]),
        scan_range_m=np.asarray(out["scan_range_m"]),
        scan_angle_min_rad=float(out["scan_angle_min_rad"]),
        scan_angle_increment_rad=float(out["scan_angle_increment_rad"]),
        scan_time_increment_s=float(out["scan_time_increment_s"]),
        range_down_stamp_s=round_to_ns(out["range_down_stamp_s"]),
        range_down_m=np.asarray(
            out["range_down_m"], np.float32
        ),  # as a sensor_msgs/Range carries it
        range_up_stamp_s=round_to_ns(out["range_up_stamp_s"]),
        range_up_m=np.asarray(out["range_up_m"], np.float32),
        imu=imus,
        depth_stamp_s=round_to_ns(out["depth_stamp_s"]),
        depth_m=np.asarray(out["depth_m"]),
        depth_shape=(sensors.depth.height, sensors.depth.width),
        truth_stamp_s=round_to_ns(truth_t),
        truth_p_world=np.asarray(p),
        truth_v_world=np.asarray(v),
        truth_q_world_body=_quaternions(np.asarray(R)),
        truth_omega_body=np.asarray(omega),
        meta={
            "name": name,
            "world": flown.name,
            "seed": int(seed),
            "sensors": asdict(sensors),
            "effects": asdict(effects),
            "simulated": True,
        },
    )
