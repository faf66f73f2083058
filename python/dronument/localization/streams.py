# SPDX-License-Identifier: BSD-3-Clause
"""The message streams both localizers take: IMUs (or odometry), rangefinders and lidar scans,
one message at a time or a whole flight merged in time order."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from tqdm.auto import tqdm

from dronument.core.arrays import count, is_numeric, number, vector
from dronument.io.flight import Flight

if TYPE_CHECKING:
    from dronument.sim.live import SensorMessages

FloatArray = NDArray[np.float64]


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


class MessageFed:
    """What both localizers share: messages one by one, or a whole flight fed in time order."""

    _native: Any

    def set_initial_pose(
        self,
        p_map: ArrayLike,
        yaw_rad: float,
        sigma: ArrayLike = (0.2, 0.2, 0.1, 0.05),
        particles: int = 1000,
    ) -> None:
        """Track from a known pose (1-sigma of x, y, z, yaw) instead of searching globally."""
        self._native.set_initial_pose(
            vector(p_map, "p_map", 3),
            number(yaw_rad, "yaw_rad"),
            vector(sigma, "sigma", 4),
            count(particles, "particles"),
        )

    def add_imu(self, t_s: float, gyro_rps: ArrayLike, accel_mps2: ArrayLike) -> None:
        """The mean reading of the IMUs (rad/s, m/s^2, body frame) at `t_s`."""
        self._native.add_imu(
            number(t_s, "t_s"), vector(gyro_rps, "gyro_rps", 3), vector(accel_mps2, "accel_mps2", 3)
        )

    def add_range(self, t_s: float, up: bool, range_m: float) -> None:
        """A rangefinder reading; NaN or out-of-range readings are invalid."""
        self._native.add_range(number(t_s, "t_s"), bool(up), number(range_m, "range_m"))

    def add_scan(
        self,
        t_s: float,
        range_m: ArrayLike,
        angle_min_rad: float,
        angle_increment_rad: float,
        time_increment_s: float,
    ) -> Any:
        """A lidar scan whose first beam is at `t_s`."""
        r = np.asarray(range_m)
        if r.ndim != 1 or not is_numeric(r):
            raise ValueError(
                f"range_m must be one number per beam (a 1-D array), got {r.dtype} {r.shape}"
            )
        return self._native.add_scan(
            number(t_s, "t_s"),
            r.astype(np.float32).tolist(),
            number(angle_min_rad, "angle_min_rad"),
            number(angle_increment_rad, "angle_increment_rad"),
            number(time_increment_s, "time_increment_s"),
        )

    def feed(
        self, messages: Flight | SensorMessages, progress: bool = False, chunk_s: float = 5.0
    ) -> None:
        """Every stream of a flight, or of one poll of live sensors, in time order, `chunk_s` at
        a time. A long flight may come in consecutive pieces, each fed in turn (its messages
        after the last piece's); a piece may hold no scan."""
        from dronument.sim.live import SensorMessages

        if not isinstance(messages, (Flight, SensorMessages)):
            raise TypeError(
                "feed takes a Flight (dronument.io.read_flight) or a LiveSensors poll "
                f"(SensorMessages), got {type(messages).__name__}"
            )
        self._feed(messages, progress, chunk_s, need_scans=False)

    def _feed(
        self,
        flight: Flight | SensorMessages,
        progress: bool,
        chunk_s: float,
        need_scans: bool = True,
    ) -> None:
        """Every stream of `flight` to the native localizer, in time order, a chunk at a time. The
        motion stream is the IMUs, or the odometry of a flight without IMUs."""
        if need_scans and len(flight.scan_stamp_s) == 0:
            raise ValueError("the flight has no lidar scans: nothing to localize with")
        odom_stamp_s = getattr(flight, "odom_stamp_s", np.zeros(0))
        if not flight.imu and len(odom_stamp_s):
            t_motion = np.asarray(odom_stamp_s, np.float64)
            pose = np.ascontiguousarray(flight.odom_pose, np.float64)
            if pose.shape != (len(t_motion), 4) or not np.isfinite(pose).all():
                raise ValueError(
                    "odometry must be N x 4 finite poses (x, y, z, yaw) for N stamps, got "
                    f"{pose.shape}"
                )
            motion = lambda cut: (self._native.run_odometry, (t_motion[cut], pose[cut]))  # noqa: E731
        else:
            t_motion, gyro, accel = imu_mean(flight)
            motion = lambda cut: (self._native.run, (t_motion[cut], gyro[cut], accel[cut]))  # noqa: E731
        if len(t_motion) == 0:
            if len(flight.scan_stamp_s):
                raise ValueError("scans without IMU (or odometry) messages: no motion to go by")
            return  # an empty piece
        t0 = min(t_motion[0], *flight.scan_stamp_s[:1])
        t1 = max(t_motion[-1], *flight.scan_stamp_s[-1:])
        edges = np.arange(t0, t1 + chunk_s, chunk_s)
        edges[-1] = np.inf
        bar = tqdm(
            total=float(t1 - t0),
            desc="localize",
            unit="s",
            disable=not progress,
            bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s [{elapsed}<{remaining}]",
        )
        streams = [
            t_motion,
            flight.range_down_stamp_s,
            flight.range_up_stamp_s,
            flight.scan_stamp_s,
        ]
        for lo, hi in zip(edges[:-1], edges[1:]):
            cut = [(s >= lo) & (s < hi) for s in streams]
            run, head = motion(cut[0])
            run(
                *head,
                flight.range_down_stamp_s[cut[1]],
                flight.range_down_m[cut[1]].astype(np.float64),
                flight.range_up_stamp_s[cut[2]],
                flight.range_up_m[cut[2]].astype(np.float64),
                flight.scan_stamp_s[cut[3]],
                np.ascontiguousarray(flight.scan_range_m[cut[3]], np.float32),
                flight.scan_angle_min_rad,
                flight.scan_angle_increment_rad,
                flight.scan_time_increment_s,
            )
            bar.update(float(min(hi, t1) - lo))
        bar.close()

    def add_odometry(self, t_s: float, p_odom: ArrayLike, yaw_rad: float) -> None:
        """Odometry instead of IMUs: the vehicle's pose in its own drifting frame at `t_s`."""
        self._native.add_odometry(float(t_s), np.asarray(p_odom, np.float64), float(yaw_rad))
