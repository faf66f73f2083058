# SPDX-License-Identifier: BSD-3-Clause
"""A long flight localized as it goes: live sensors polled a piece at a time over laps of the
nave, each piece fed to the full localizer, which hands its estimates over after every piece
(:meth:`Localizer.drain`) so that memory stays bounded however long the flight. Per window of
flight time: the process's resident memory, the computing time per second of flight and the
fused error against the flown trajectory (evaluation only; the localizer never sees it)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
from numpy.typing import NDArray
from tqdm.auto import tqdm

from dronument.localization.pipeline import Localizer
from dronument.localization.status import FusedStatus
from dronument.map.localization_map import LocalizationMap
from dronument.sim.flight import SensorConfig
from dronument.sim.trajectory import FlightTrajectory
from dronument.sim.world import World

FloatArray = NDArray[np.float64]

#: The takeoff spot of the laps (world frame, x y) and their loop of level legs (m).
LAP_START_XY = (8.0, 0.0)
LAP_LEGS_M = ((4.0, 0.0), (4.0, -1.5), (0.0, -1.5), (0.0, 0.0))


def lap_flight(lmap: LocalizationMap, duration_s: float, height_m: float = 1.5) -> FlightTrajectory:
    """A takeoff at (8, 0) (world) to `height_m`, then laps of a 4 x 1.5 m loop of level legs
    along and across the nave (1.2 m/s, 0.3 s stops) until `duration_s`, world frame."""
    from dronument.control.references import concatenate, takeoff
    from dronument.sim.dynamics import MultirotorSettings
    from dronument.sim.trajectory import plan

    if not np.isfinite(duration_s) or duration_s <= 0:
        raise ValueError(f"duration_s must be positive and finite, got {duration_s}")
    shift = np.asarray(lmap.origin_shift_m, np.float64)
    x, y = LAP_START_XY
    floor_world = lmap.ground_z(x - shift[0], y - shift[1]) + shift[2]
    up = takeoff([x, y, floor_world + MultirotorSettings().rest_height_m], height_m, hover_s=1.0)
    top = up.p_world[-1]
    legs = [top] + [top + [dx, dy, 0.0] for dx, dy in LAP_LEGS_M]
    lap = plan(legs, 1.2, hover_s=[0.0] + [0.3] * len(LAP_LEGS_M))
    laps = max(1, int(np.ceil((duration_s - up.duration_s) / lap.duration_s)))
    return concatenate(up, *([lap] * laps))


def resident_mb() -> float:
    """The process's resident memory now (MB), from /proc (NaN where there is none)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
    except (OSError, ValueError, IndexError):
        return float("nan")
    return pages * os.sysconf("SC_PAGE_SIZE") / 1e6


@dataclass
class EnduranceWindow:
    """One window of flight time."""

    t_end_s: float  #: flight time at the window's end (from the takeoff)
    rss_mb: float  #: resident memory at the window's end
    localize_s: float  #: computing time of the localizer over the window
    sensors_s: float  #: computing time of the simulated sensors over the window
    fused_rmse_m: float  #: fused position error over the window (every started sample)
    fused_max_m: float
    local_share: float  #: share of the window's fused samples last corrected by the ICP


@dataclass
class EnduranceResult:
    duration_s: float
    piece_s: float
    drained: bool
    windows: list[EnduranceWindow]

    def summary(self) -> dict[str, Any]:
        """The figures: memory growth after the first window, the time per second of flight
        of the first and last windows and their ratio, the worst window's error."""
        w = self.windows
        per_s = np.array([x.localize_s for x in w]) / (np.diff([0.0] + [x.t_end_s for x in w]))
        return {
            "duration_s": self.duration_s,
            "piece_s": self.piece_s,
            "drained": self.drained,
            "rss_first_window_mb": w[0].rss_mb,
            "rss_end_mb": w[-1].rss_mb,
            "rss_growth_after_first_window_mb": w[-1].rss_mb - w[0].rss_mb,
            "rss_max_mb": max(x.rss_mb for x in w),
            "localize_s_per_flight_s_first": float(per_s[0]),
            "localize_s_per_flight_s_last": float(per_s[-1]),
            "localize_s_per_flight_s_median": float(np.median(per_s)),
            "last_over_first": float(per_s[-1] / per_s[0]),
            "realtime_factor": float(self.duration_s / sum(x.localize_s for x in w)),
            "fused_rmse_m_worst_window": _worst([x.fused_rmse_m for x in w]),
            "fused_max_m": _worst([x.fused_max_m for x in w]),
            "local_share_min": min(x.local_share for x in w),
        }


def _worst(values: list[float]) -> float:
    """The largest of `values`, NaN when none is finite (a run whose errors were not kept)."""
    finite = [v for v in values if np.isfinite(v)]
    return max(finite) if finite else float("nan")


def endurance_run(
    world: World,
    lmap: LocalizationMap,
    duration_s: float = 3600.0,
    piece_s: float = 10.0,
    window_s: float = 300.0,
    drain: bool = True,
    sensors: SensorConfig = SensorConfig(),
    seed: int = 0,
    progress: bool = True,
    trajectory: Optional[FlightTrajectory] = None,
) -> EnduranceResult:
    """Fly laps of the nave (:func:`lap_flight`, or `trajectory`, world frame) for `duration_s`,
    the sensors polled every `piece_s` and each piece localized at once from the takeoff pose;
    with `drain` the localizer's estimates are taken after every piece (bounded memory), else
    they stay in it (the baseline: memory grows with the flight). Figures per `window_s`."""
    from dronument.eval.experiments import TAKEOFF_SIGMA
    from dronument.sim.live import LiveSensors

    if not (np.isfinite(piece_s) and piece_s > 0 and np.isfinite(window_s) and window_s > 0):
        raise ValueError(f"piece_s and window_s must be positive, got {piece_s}, {window_s}")
    if window_s < piece_s:
        raise ValueError(f"window_s ({window_s}) must hold at least one piece ({piece_s})")
    path = trajectory if trajectory is not None else lap_flight(lmap, duration_s)
    t0 = float(path.t_s[0])
    if path.t_s[-1] - t0 < duration_s - 1e-9:
        raise ValueError(
            f"the trajectory lasts {path.t_s[-1] - t0:.1f} s, shorter than duration_s={duration_s}"
        )
    shift = np.asarray(lmap.origin_shift_m, np.float64)
    loc = Localizer(lmap, seed=seed)
    loc.set_initial_pose(path.p_world[0] - shift, float(path.yaw_rad[0]), TAKEOFF_SIGMA)
    live = LiveSensors(world, sensors, seed=seed, t0_s=t0)
    windows: list[EnduranceWindow] = []
    acc = {"localize_s": 0.0, "sensors_s": 0.0, "err2": [], "local": 0, "fused": 0}
    ends = np.arange(piece_s, duration_s + 1e-9, piece_s)
    for t_rel in tqdm(ends, desc="endurance", unit="piece", disable=not progress):
        a = time.perf_counter()
        messages = live.poll(path, t0 + float(t_rel))
        b = time.perf_counter()
        loc.feed(messages)
        fused = loc.drain().fused if drain else None
        c = time.perf_counter()
        acc["sensors_s"] += b - a
        acc["localize_s"] += c - b
        if fused is not None and len(fused):
            truth = np.column_stack(
                [np.interp(fused.t_s, path.t_s, path.p_world[:, k]) - shift[k] for k in range(3)]
            )
            started = fused.status != FusedStatus.UNINITIALIZED
            acc["err2"].append(np.sum((fused.p_map - truth) ** 2, axis=1)[started])
            acc["local"] += int((fused.status == FusedStatus.LOCAL).sum())
            acc["fused"] += len(fused)
        if t_rel + 1e-9 >= (len(windows) + 1) * window_s or t_rel == ends[-1]:
            err = np.concatenate(acc["err2"]) if acc["err2"] else np.zeros(0)
            windows.append(
                EnduranceWindow(
                    t_end_s=float(t_rel),
                    rss_mb=resident_mb(),
                    localize_s=acc["localize_s"],
                    sensors_s=acc["sensors_s"],
                    fused_rmse_m=float(np.sqrt(err.mean())) if len(err) else float("nan"),
                    fused_max_m=float(np.sqrt(err.max())) if len(err) else float("nan"),
                    local_share=acc["local"] / acc["fused"] if acc["fused"] else 0.0,
                )
            )
            acc = {"localize_s": 0.0, "sensors_s": 0.0, "err2": [], "local": 0, "fused": 0}
    return EnduranceResult(float(duration_s), float(piece_s), bool(drain), windows)
