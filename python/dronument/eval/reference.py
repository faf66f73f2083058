# SPDX-License-Identifier: BSD-3-Clause
"""The one way estimates are compared with a reference: a :class:`Reference` trajectory in the
map frame (ground truth of a simulated flight, or a recorded reference such as SLAM-corrected
poses), interpolated at the estimates' times, with outages where nothing is judged."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument.core.geometry import wrap_angle, yaw_of_quaternion
from dronument.io.flight import Flight

FloatArray = NDArray[np.float64]


def truth_in_map(
    flight: Flight, origin_shift_m: ArrayLike = (0.0, 0.0, 0.0)
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Ground-truth times, positions and headings of a flight in a map's frame."""
    yaw = yaw_of_quaternion(flight.truth_q_world_body)
    return flight.truth_stamp_s, flight.truth_p_world - np.asarray(origin_shift_m, np.float64), yaw


@dataclass(frozen=True)
class Reference:
    """A reference trajectory in the map frame: times, positions and headings. Consecutive
    samples more than `max_gap_s` apart bound an outage, where no estimate is judged."""

    t_s: FloatArray
    p_map: FloatArray
    yaw_rad: FloatArray
    max_gap_s: float = 0.5
    label: str = "ground truth"

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, np.float64)
        p = np.asarray(self.p_map, np.float64)
        yaw = np.asarray(self.yaw_rad, np.float64)
        if t.ndim != 1 or len(t) < 2:
            raise ValueError(f"a reference needs at least two samples, got {t.size}")
        if p.shape != (len(t), 3) or yaw.shape != (len(t),):
            raise ValueError(
                f"reference positions must be N x 3 and headings N for N = {len(t)} times, "
                f"got {p.shape} and {yaw.shape}"
            )
        if not (np.isfinite(t).all() and np.isfinite(p).all() and np.isfinite(yaw).all()):
            raise ValueError("the reference has NaN or infinite entries")
        if np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0))
            raise ValueError(
                f"reference time does not increase: sample {k + 1} at {t[k + 1]:.6f} s "
                f"follows {t[k]:.6f} s"
            )
        if not self.max_gap_s > 0:
            raise ValueError(f"max_gap_s must be positive, got {self.max_gap_s}")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "p_map", p)
        object.__setattr__(self, "yaw_rad", yaw)

    @classmethod
    def from_flight(
        cls, flight, origin_shift_m: ArrayLike = (0.0, 0.0, 0.0), max_gap_s: float = 0.5
    ) -> "Reference":
        """The ground truth of a flight (simulated, or a log with a reference topic) in a map's
        frame."""
        if len(flight.truth_stamp_s) < 2:
            raise ValueError(
                "the flight has no ground truth to evaluate against (no pose or odometry topic)"
            )
        t, p, yaw = truth_in_map(flight, origin_shift_m)
        return cls(t, p, yaw, max_gap_s=max_gap_s)

    def without(self, outages_s: list[tuple[float, float]]) -> "Reference":
        """The reference with the samples inside the given (start, end) intervals removed."""
        keep = np.ones(len(self.t_s), bool)
        for start, end in outages_s:
            keep &= ~((self.t_s >= start) & (self.t_s <= end))
        return Reference(
            self.t_s[keep], self.p_map[keep], self.yaw_rad[keep], self.max_gap_s, self.label
        )

    def outages(self) -> list[tuple[float, float]]:
        """The (start, end) times of the gaps longer than max_gap_s."""
        gaps = np.flatnonzero(np.diff(self.t_s) > self.max_gap_s)
        return [(float(self.t_s[k]), float(self.t_s[k + 1])) for k in gaps]

    def at(self, t_s: ArrayLike) -> tuple[NDArray[np.bool_], FloatArray, FloatArray]:
        """(valid, positions, headings) at the times `t_s`: valid where the time lies within the
        reference span and not inside an outage."""
        t = np.asarray(t_s, np.float64)
        k = np.searchsorted(self.t_s, t, side="right") - 1
        inside = (t >= self.t_s[0]) & (t <= self.t_s[-1])
        k = np.clip(k, 0, len(self.t_s) - 2)
        valid = inside & (self.t_s[k + 1] - self.t_s[k] <= self.max_gap_s)
        p = np.stack([np.interp(t, self.t_s, self.p_map[:, i]) for i in range(3)], axis=1)
        yaw = wrap_angle(np.interp(t, self.t_s, np.unwrap(self.yaw_rad)))
        return valid, p, yaw

    def errors(
        self, t_s: ArrayLike, p_map: ArrayLike, yaw_rad: ArrayLike
    ) -> tuple[NDArray[np.bool_], FloatArray, FloatArray]:
        """(valid, position errors, heading errors) of estimates at the times `t_s`: estimate
        minus reference, N x 3 (or N x 2 for planar positions) in metres, and signed wrapped
        heading errors in radians; `valid` as in :meth:`at`."""
        t = np.asarray(t_s, np.float64)
        p = np.asarray(p_map, np.float64)
        if p.ndim != 2 or p.shape[0] != len(t) or p.shape[1] not in (2, 3):
            raise ValueError(
                f"positions must be N x 3 (or N x 2) for N = {len(t)} times, got {p.shape}"
            )
        valid, p_ref, yaw_ref = self.at(t)
        return (
            valid,
            p - p_ref[:, : p.shape[1]],
            wrap_angle(np.asarray(yaw_rad, np.float64) - yaw_ref),
        )

    def motion(self) -> dict[str, float]:
        """Length (m), duration (s), average and maximum linear velocity (m/s) of the reference.
        Steps across an outage count by their straight chord; velocities come from steps within
        the reference's own sampling."""
        step = np.linalg.norm(np.diff(self.p_map, axis=0), axis=1)
        dt = np.diff(self.t_s)
        within = dt <= self.max_gap_s
        length = float(step.sum())
        duration = float(self.t_s[-1] - self.t_s[0])
        v = step[within] / dt[within]
        return {
            "length_m": length,
            "duration_s": duration,
            "avg_velocity_mps": length / duration,
            "max_velocity_mps": float(v.max()) if len(v) else float("nan"),
        }
