# SPDX-License-Identifier: BSD-3-Clause
"""References the tracker follows, as :class:`~dronument.sim.trajectory.FlightTrajectory`
samples (position, velocity, acceleration, heading over time, world frame): hover, takeoff to a
height, landing, loops of a closed path and joins of several; waypoints, paths and recorded
flights come from :func:`~dronument.sim.trajectory.plan` and
:func:`~dronument.sim.trajectory.replay_tum`. :func:`check_reference` refuses a reference that
leaves the map's known free space or exceeds the limits, before anything flies."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from dronument.map.occupancy import OccupancyMap
from dronument.sim.trajectory import FlightTrajectory, plan


def _point(p: ArrayLike, name: str) -> np.ndarray:
    out = np.asarray(p, np.float64).reshape(-1)
    if out.shape != (3,) or not np.isfinite(out).all():
        raise ValueError(f"{name} must be 3 finite coordinates (m), got {p!r}")
    return out


def hover(
    p_world: ArrayLike, duration_s: float, yaw_rad: float = 0.0, rate_hz: float = 100.0
) -> FlightTrajectory:
    """Hold `p_world` at heading `yaw_rad` for `duration_s`."""
    p = _point(p_world, "p_world")
    if not (duration_s > 0 and rate_hz > 0 and np.isfinite(yaw_rad)):
        raise ValueError("hover needs a positive duration and rate and a finite heading")
    n = max(int(np.ceil(duration_s * rate_hz)) + 1, 2)
    t = np.linspace(0.0, duration_s, n)
    zero = np.zeros((n, 3))
    return FlightTrajectory(t, np.repeat(p[None], n, axis=0), zero, zero, np.full(n, yaw_rad))


def takeoff(
    p_floor_world: ArrayLike,
    height_m: float,
    speed_mps: float = 0.5,
    max_accel_mps2: float = 0.5,
    yaw_rad: float = 0.0,
    hover_s: float = 2.0,
) -> FlightTrajectory:
    """Straight up from `p_floor_world` by `height_m` (a minimum-jerk climb), then a hover of
    `hover_s` to stabilize."""
    p = _point(p_floor_world, "p_floor_world")
    if not height_m > 0:
        raise ValueError(f"takeoff height must be positive, got {height_m}")
    top = p + [0.0, 0.0, height_m]
    return plan([p, top], speed_mps, max_accel_mps2, hover_s=[0.0, hover_s], yaw_rad=yaw_rad)


def landing(
    p_world: ArrayLike,
    floor_z_m: float,
    speed_mps: float = 0.3,
    max_accel_mps2: float = 0.5,
    yaw_rad: float = 0.0,
    press_m: float = 0.3,
) -> FlightTrajectory:
    """Down from `p_world` to `press_m` below the floor at `floor_z_m`: the reference keeps
    descending through the floor so the vehicle settles on it; touchdown is detected from the
    vehicle's apparent weight (see the flight loop), not from the reference."""
    p = _point(p_world, "p_world")
    if not (np.isfinite(floor_z_m) and p[2] > floor_z_m):
        raise ValueError(f"landing must start above the floor at {floor_z_m} m, got z = {p[2]} m")
    if not press_m >= 0:
        raise ValueError(f"press_m must be >= 0, got {press_m}")
    bottom = np.array([p[0], p[1], floor_z_m - press_m])
    return plan([p, bottom], speed_mps, max_accel_mps2, hover_s=0.0, yaw_rad=yaw_rad)


def concatenate(*parts: FlightTrajectory, tolerance_m: float = 0.01) -> FlightTrajectory:
    """One reference flying `parts` one after the other; each must start where the previous
    ends (within `tolerance_m`). Times are shifted so the result starts at the first part's."""
    if not parts:
        raise ValueError("nothing to concatenate")
    t, p, v, a, yaw = [parts[0].t_s], [parts[0].p_world], [parts[0].v_world], [], []
    a.append(parts[0].a_world)
    yaw.append(parts[0].yaw_rad)
    end = parts[0].t_s[-1]
    for k, part in enumerate(parts[1:], start=1):
        gap = float(np.linalg.norm(part.p_world[0] - p[-1][-1]))
        if gap > tolerance_m:
            raise ValueError(f"part {k} starts {gap:.3f} m from where part {k - 1} ends")
        dt = np.diff(part.t_s[:2])[0]
        shift = end + dt - part.t_s[0]
        t.append(part.t_s + shift)
        p.append(part.p_world)
        v.append(part.v_world)
        a.append(part.a_world)
        yaw.append(np.unwrap(np.r_[yaw[-1][-1], part.yaw_rad])[1:])
        end = t[-1][-1]
    cat = np.concatenate
    return FlightTrajectory(cat(t), cat(p), cat(v), cat(a), cat(yaw))


def reverse(path: FlightTrajectory) -> FlightTrajectory:
    """`path` flown backwards from its end to its start, at the same pace (its known free
    space is the same: a way back home)."""
    t = path.t_s[-1] - path.t_s[::-1]
    return FlightTrajectory(
        t + path.t_s[0],
        path.p_world[::-1].copy(),
        -path.v_world[::-1],
        path.a_world[::-1].copy(),
        path.yaw_rad[::-1].copy(),
        path.level,
    )


def loop(path: FlightTrajectory, laps: int, tolerance_m: float = 0.01) -> FlightTrajectory:
    """A closed `path` (ending where it starts) flown `laps` times."""
    if laps < 1:
        raise ValueError(f"laps must be at least 1, got {laps}")
    gap = float(np.linalg.norm(path.p_world[-1] - path.p_world[0]))
    if gap > tolerance_m:
        raise ValueError(f"the path does not close: it ends {gap:.3f} m from its start")
    return concatenate(*([path] * laps), tolerance_m=tolerance_m)


@dataclass(frozen=True)
class ReferenceLimits:
    """What a reference may ask of the vehicle (the tracker's limits, with some margin)."""

    horizontal_speed_mps: float = 2.5
    ascending_speed_mps: float = 1.5
    descending_speed_mps: float = 1.5
    acceleration_mps2: float = 3.0
    clearance_m: float = 0.5
    min_height_m: float = -np.inf
    max_height_m: float = np.inf


def check_reference(
    reference: FlightTrajectory,
    occupancy_map: OccupancyMap,
    limits: ReferenceLimits = ReferenceLimits(),
    every: int = 5,
) -> None:
    """Refuse (ValueError naming the first offending time and position) a reference that asks
    for more than `limits`, or whose samples lie in space the map does not know to be free, or
    closer than the clearance to anything occupied or unknown. The reference must be in the
    map's frame; the map is the prepared one (what planners know), never the world."""
    v, a, t, p = reference.v_world, reference.a_world, reference.t_s, reference.p_world
    speed_h = np.linalg.norm(v[:, :2], axis=1)
    for name, bad in (
        (
            f"horizontal speed over {limits.horizontal_speed_mps} m/s",
            speed_h > limits.horizontal_speed_mps + 1e-9,
        ),
        (
            f"ascent over {limits.ascending_speed_mps} m/s",
            v[:, 2] > limits.ascending_speed_mps + 1e-9,
        ),
        (
            f"descent over {limits.descending_speed_mps} m/s",
            -v[:, 2] > limits.descending_speed_mps + 1e-9,
        ),
        (
            f"acceleration over {limits.acceleration_mps2} m/s^2",
            np.linalg.norm(a, axis=1) > limits.acceleration_mps2 + 1e-9,
        ),
        (
            f"height outside [{limits.min_height_m}, {limits.max_height_m}] m",
            (p[:, 2] < limits.min_height_m) | (p[:, 2] > limits.max_height_m),
        ),
    ):
        if bad.any():
            k = int(np.argmax(bad))
            raise ValueError(
                f"the reference asks for {name} at t = {t[k]:.2f} s, p = {p[k].round(2)}"
            )
    idx = np.arange(0, len(t), max(int(every), 1))
    # Takeoff and landing samples (near, on or pressing into the floor) are judged at and above
    # the clearance height over the map's lowest level: the column over the spot must be free.
    floor_z = occupancy_map.bounds()[0][2] + occupancy_map.resolution_m
    centres = p[idx].copy()
    near_floor = centres[:, 2] < floor_z + 2 * limits.clearance_m
    centres[:, 2] = np.maximum(centres[:, 2], floor_z + limits.clearance_m)
    offsets = _sphere_offsets(limits.clearance_m)
    states = occupancy_map.occupancy((centres[:, None, :] + offsets[None]).reshape(-1, 3))
    states = states.reshape(len(idx), len(offsets))
    judged = np.where(near_floor[:, None], offsets[None, :, 2] >= 0, True)
    blocked = ((states != 0) & judged).any(axis=1)
    if blocked.any():
        j = int(np.argmax(blocked))
        k = int(idx[j])
        what = "occupied" if (states.reshape(len(idx), -1)[j] == 1).any() else "unknown"
        raise ValueError(
            f"the reference passes within {limits.clearance_m} m of {what} space at "
            f"t = {t[k]:.2f} s, p = {p[k].round(2)} (map frame): refused before flight"
        )


def _sphere_offsets(radius_m: float) -> np.ndarray:
    """The centre, and 26 directions at `radius_m` (a cube's corners, edges and faces)."""
    d = np.array([[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)], float)
    norm = np.linalg.norm(d, axis=1)
    d[norm > 0] /= norm[norm > 0, None]
    return d * radius_m
