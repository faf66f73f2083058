# SPDX-License-Identifier: BSD-3-Clause
"""Flight trajectories: smooth, dynamically feasible paths through waypoints, the paper's three
church trials, and real UAV flights (TUM files) replayed inside a world."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument import _core
from dronument.core.geometry import yaw_of_quaternion
from dronument.io.tum import read_tum

FloatArray = NDArray[np.float64]
#: The paper's real church flights (Table): length [m], average and peak speed [m/s].
PAPER_TRIALS = {1: (24.05, 0.36, 1.59), 2: (45.81, 0.49, 2.29), 3: (21.16, 0.51, 1.73)}


@dataclass(frozen=True)
class FlightTrajectory:
    """Samples of a flight in the world frame (z up): time, position, velocity, acceleration,
    yaw."""

    t_s: FloatArray
    p_world: FloatArray
    v_world: FloatArray
    a_world: FloatArray
    yaw_rad: FloatArray
    #: a vehicle that keeps its body level (ground robot) instead of tilting like a multirotor
    level: bool = False

    def __post_init__(self) -> None:
        n = len(self.t_s)
        if n < 2 or np.any(np.diff(self.t_s) <= 0):
            raise ValueError(
                "a trajectory needs at least two samples with strictly increasing time"
            )
        for name in ("p_world", "v_world", "a_world"):
            if getattr(self, name).shape != (n, 3):
                raise ValueError(f"{name} must be {n} x 3, got {getattr(self, name).shape}")
        if self.yaw_rad.shape != (n,):
            raise ValueError(f"yaw_rad must have {n} entries")
        if not all(
            np.isfinite(getattr(self, k)).all()
            for k in ("t_s", "p_world", "v_world", "a_world", "yaw_rad")
        ):
            raise ValueError("a trajectory must be finite (no NaN or inf)")

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(np.diff(self.p_world, axis=0), axis=1).sum())

    @property
    def speed_mps(self) -> FloatArray:
        return np.linalg.norm(self.v_world, axis=1)

    @property
    def average_speed_mps(self) -> float:
        return self.length_m / self.duration_s

    def native(self) -> _core.Trajectory:
        return _core.Trajectory(
            self.t_s, self.p_world, self.v_world, self.a_world, self.yaw_rad, bool(self.level)
        )


def _min_jerk(n: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """s, ds/dtau, d2s/dtau2 of the rest-to-rest minimum-jerk profile on tau in [0, 1]."""
    tau = np.linspace(0.0, 1.0, n)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = 30 * tau**2 - 60 * tau**3 + 30 * tau**4
    dds = 60 * tau - 180 * tau**2 + 120 * tau**3
    return s, ds, dds


def plan(
    waypoints_m: ArrayLike,
    peak_speed_mps: Sequence[float] | float = 0.8,
    max_accel_mps2: float = 1.5,
    hover_s: Sequence[float] | float = 1.0,
    yaw_rad: Sequence[float] | float = 0.0,
    max_yaw_rate_rps: float = 0.5,
    rate_hz: float = 200.0,
) -> FlightTrajectory:
    """Stop-and-go flight through waypoints: a minimum-jerk leg between consecutive waypoints
    (peak speed `peak_speed_mps` per leg, slowed where `max_accel_mps2` demands) and a hover
    after each arrival (`hover_s` per waypoint, the first before departure), during which the
    yaw turns to that waypoint's heading within `max_yaw_rate_rps`."""
    wp = np.asarray(waypoints_m, np.float64)
    if wp.ndim != 2 or wp.shape[1] != 3 or len(wp) < 2 or not np.isfinite(wp).all():
        raise ValueError("waypoints_m must be K x 3 (K >= 2) finite positions")
    legs = len(wp) - 1
    peak = np.broadcast_to(np.asarray(peak_speed_mps, np.float64), (legs,))
    hover = np.broadcast_to(np.asarray(hover_s, np.float64), (len(wp),))
    yaw = np.broadcast_to(np.asarray(yaw_rad, np.float64), (len(wp),))
    if (
        np.any(peak <= 0)
        or max_accel_mps2 <= 0
        or max_yaw_rate_rps <= 0
        or np.any(hover < 0)
        or rate_hz <= 0
    ):
        raise ValueError(
            "speeds, acceleration, yaw rate and rate must be positive and hover times >= 0"
        )
    dt = 1.0 / rate_hz
    t_parts, p_parts, v_parts, a_parts, yaw_parts = [], [], [], [], []
    t = 0.0
    heading = yaw[0]

    def hold(p: FloatArray, duration: float, yaw_from: float, yaw_to: float) -> None:
        nonlocal t
        turn = yaw_to - yaw_from
        turn = (turn + np.pi) % (2 * np.pi) - np.pi
        duration = max(duration, 1.875 * abs(turn) / max_yaw_rate_rps)
        n = max(int(np.ceil(duration / dt)), 1)
        s, _, _ = _min_jerk(n + 1)
        t_parts.append(t + np.arange(n) * dt)
        p_parts.append(np.repeat(p[None], n, axis=0))
        v_parts.append(np.zeros((n, 3)))
        a_parts.append(np.zeros((n, 3)))
        yaw_parts.append(yaw_from + turn * s[:n])
        t += n * dt

    for k in range(legs):
        hold(wp[k], float(hover[k]), heading, float(yaw[k]))
        heading = float(yaw[k])
        delta = wp[k + 1] - wp[k]
        length = float(np.linalg.norm(delta))
        if length < 1e-9:
            continue
        # Minimum jerk: peak speed 1.875 L / T, peak acceleration 5.774 L / T^2.
        duration = max(1.875 * length / peak[k], np.sqrt(5.774 * length / max_accel_mps2))
        n = max(int(np.ceil(duration / dt)), 2)
        duration = n * dt
        s, ds, dds = _min_jerk(n + 1)
        t_parts.append(t + np.arange(n) * dt)
        p_parts.append(wp[k] + s[:n, None] * delta)
        v_parts.append(ds[:n, None] * delta / duration)
        a_parts.append(dds[:n, None] * delta / duration**2)
        yaw_parts.append(np.full(n, heading))
        t += duration
    hold(wp[-1], float(hover[-1]), heading, float(yaw[-1]))
    return FlightTrajectory(
        np.concatenate(t_parts),
        np.concatenate(p_parts),
        np.concatenate(v_parts),
        np.concatenate(a_parts),
        np.concatenate(yaw_parts),
    )


def collisions(
    world, trajectory: FlightTrajectory, radius_m: float = 0.35, every: int = 5
) -> NDArray[np.int64]:
    """Indices of samples where a vehicle of `radius_m` (a vertical disc +-0.1 m) touches a
    solid of `world` (glass included). Samples at the start and end on the floor are checked
    above the skids only."""
    angles = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1) * radius_m
    offsets = np.concatenate(
        [ring + [0, 0, dz] for dz in (0.0, 0.1)] + [np.zeros((1, 3)) + [0, 0, 0.1]]
    )
    idx = np.arange(0, len(trajectory.t_s), every)
    probes = trajectory.p_world[idx, None, :] + offsets[None]
    inside = world.contains(probes.reshape(-1, 3)).reshape(len(idx), -1).any(axis=1)
    return idx[inside]


def _check_free(world, trajectory: FlightTrajectory, what: str) -> FlightTrajectory:
    if world is not None:
        hit = collisions(world, trajectory)
        if len(hit):
            p = trajectory.p_world[hit[0]]
            raise ValueError(
                f"{what} passes through a solid at t = {trajectory.t_s[hit[0]]:.2f} s, "
                f"p = ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f}) m"
            )
    return trajectory


def paper_trial(
    number: int, world=None, takeoff_z_m: float = 0.15, altitude_m: float = 2.3
) -> FlightTrajectory:
    """One of the paper's three church flights re-created in the default church: the same
    length, average and peak speed, with a takeoff from the floor. Checked collision-free in
    `world` when given."""
    if number not in PAPER_TRIALS:
        raise ValueError(f"trial must be 1, 2 or 3, got {number}")
    length, average, peak = PAPER_TRIALS[number]
    z = altitude_m
    layouts = {  # ground start, then level legs; the last leg is trimmed or extended to the length
        1: ([8.0, 0.0], [[18.0, 0.0], [18.0, -2.5], [12.0, -2.5], [12.0, 0.0], [8.0, 0.0]], 0.8),
        2: ([8.0, 0.0], [[26.0, 0.0], [26.0, 2.5], [8.0, 2.5], [8.0, 0.0], [12.0, 0.0]], 1.0),
        3: ([10.0, 0.0], [[20.5, 0.0], [20.5, -3.5], [18.0, -3.5]], 1.0),
    }
    start, legs, other_speed = layouts[number]
    wp = [[*start, takeoff_z_m], [*start, z]] + [[x, y, z] for x, y in legs]
    wp = np.asarray(wp, np.float64)
    lengths = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    excess = lengths.sum() - length
    last = wp[-1] - wp[-2]
    wp[-1] = wp[-2] + last * (1.0 - excess / np.linalg.norm(last))
    lengths = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    speeds = np.full(len(lengths), other_speed)
    speeds[0] = 0.5  # takeoff
    speeds[int(np.argmax(lengths))] = peak
    moving = plan(wp, speeds, hover_s=0.0)
    # Hover time brings the average speed to the paper's: spread over every stop.
    hover_total = max(length / average - moving.duration_s, 0.0)
    trajectory = plan(wp, speeds, hover_s=hover_total / len(wp))
    return _check_free(world, trajectory, f"trial {number}")


def replay_tum(
    path: str | Path,
    world=None,
    box_min_m: ArrayLike = (3.0, -3.0, 1.5),
    box_max_m: ArrayLike = (27.0, 3.0, 4.0),
    max_duration_s: Optional[float] = 120.0,
    rate_hz: float = 100.0,
) -> FlightTrajectory:
    """A real flight's shape (TUM file) fitted into the box [box_min_m, box_max_m] of a world:
    translated and uniformly scaled down when larger (speeds scale with it), resampled at
    `rate_hz`, smoothed, and checked collision-free in `world` when given."""
    t, p, q = read_tum(path)
    order = np.argsort(t, kind="stable")
    t, p, q = t[order], p[order], q[order]
    keep = np.concatenate([[True], np.diff(t) > 0])
    t, p, q = t[keep], p[keep], q[keep]
    if len(t) < 2:
        raise ValueError(
            f"'{path}' holds fewer than two distinct stamps: not a TUM trajectory to replay"
        )
    t = t - t[0]
    if max_duration_s is not None:
        keep = t <= max_duration_s
        t, p, q = t[keep], p[keep], q[keep]
    lo, hi = np.asarray(box_min_m, np.float64), np.asarray(box_max_m, np.float64)
    extent = p.max(axis=0) - p.min(axis=0)
    scale = min(1.0, float(np.min((hi - lo) / np.maximum(extent, 1e-6))))
    p = (p - (p.min(axis=0) + p.max(axis=0)) / 2) * scale + (lo + hi) / 2
    yaw = np.unwrap(yaw_of_quaternion(q))
    grid = np.arange(0.0, t[-1], 1.0 / rate_hz)
    p = np.stack([np.interp(grid, t, p[:, k]) for k in range(3)], axis=1)
    yaw = np.interp(grid, t, yaw)
    kernel = np.hanning(int(rate_hz * 0.5) | 1)
    kernel /= kernel.sum()
    pad = len(kernel) // 2
    smooth = lambda x: np.convolve(np.pad(x, pad, mode="edge"), kernel, mode="valid")  # noqa: E731
    p = np.stack([smooth(p[:, k]) for k in range(3)], axis=1)
    v = np.gradient(p, grid, axis=0)
    a = np.gradient(np.stack([smooth(v[:, k]) for k in range(3)], axis=1), grid, axis=0)
    return _check_free(world, FlightTrajectory(grid, p, v, a, smooth(yaw)), f"'{Path(path).name}'")
