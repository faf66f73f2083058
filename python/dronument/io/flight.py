# SPDX-License-Identifier: BSD-3-Clause
"""A flight in memory: every stream of one flight, simulated or recorded, one array per
quantity; what the flight-log readers return and the localizers take."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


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
    imu: list[
        dict[str, FloatArray]
    ]  #: per IMU: stamp_s, gyro_rps, accel_mps2 (and true biases if simulated)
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

    def delayed(self, dt_s: float) -> "Flight":
        """The same flight with every stream's times moved later by `dt_s` seconds."""
        if not np.isfinite(dt_s):
            raise ValueError(f"a flight can only be delayed by a finite time, got {dt_s}")
        return replace(
            self,
            scan_stamp_s=self.scan_stamp_s + dt_s,
            range_down_stamp_s=self.range_down_stamp_s + dt_s,
            range_up_stamp_s=self.range_up_stamp_s + dt_s,
            imu=[{**d, "stamp_s": d["stamp_s"] + dt_s} for d in self.imu],
            depth_stamp_s=self.depth_stamp_s + dt_s,
            truth_stamp_s=self.truth_stamp_s + dt_s,
            odom_stamp_s=self.odom_stamp_s + dt_s,
        )

    @property
    def duration_s(self) -> float:
        return (
            float(self.truth_stamp_s[-1] - self.truth_stamp_s[0])
            if len(self.truth_stamp_s)
            else 0.0
        )
