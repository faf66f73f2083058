# SPDX-License-Identifier: BSD-3-Clause
"""The main job on the embedded default world: build the church, survey it and prepare the map,
cast a scan, then localize two flights in the map (a global start and the paper's trial 1)."""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from dronument.world import ChurchParams, church


@dataclass(frozen=True)
class DemoResult:
    output_dir: Path
    figure: Path
    summary: Path
    localization_figures: tuple[Path, ...] = ()


def horizontal_scan_directions(n_beams: int = 800, yaw_rad: float = 0.0, roll_rad: float = 0.0) -> np.ndarray:
    """Unit directions (map frame) of a 360-degree planar scan: R_z(yaw) R_x(roll) (cos a, sin a, 0)."""
    angles = np.linspace(-np.pi, np.pi, n_beams, endpoint=False)
    d_body = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    cr, sr, cy, sy = np.cos(roll_rad), np.sin(roll_rad), np.cos(yaw_rad), np.sin(yaw_rad)
    R_x = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    R_z = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return d_body @ (R_z @ R_x).T


def run(output_dir: Path, seed: int = 0, resolution_m: float = 0.1) -> DemoResult:
    """Run the demo and write a figure and a JSON summary into `output_dir`."""
    import matplotlib.pyplot as plt

    from dronument.plotting import map_views

    output_dir.mkdir(parents=True, exist_ok=True)
    steps = tqdm(total=6, desc="demo", unit="step")
    params = ChurchParams(seed=seed)
    world = church(params)
    steps.update()
    t0 = time.perf_counter()
    occupancy_map = world.voxelize(resolution_m)
    occupancy_map.prepare_fast_queries()
    map_seconds = time.perf_counter() - t0
    steps.update()
    sensor_m = np.array([12.3, -1.7, 2.5])
    dirs = horizontal_scan_directions(800, yaw_rad=0.3, roll_rad=np.deg2rad(3.0))
    exact = world.cast_rays(sensor_m, dirs, 25.0)
    voxel = occupancy_map.cast_rays(sensor_m, dirs, 25.0)
    both = exact.hit & voxel.hit
    steps.update()
    fig = map_views(occupancy_map, sensor_m, exact.hit_map[exact.hit], title="Dronument demo: default church")
    figure = output_dir / "church_scan.png"
    fig.savefig(figure, dpi=110)
    plt.close(fig)
    summary = output_dir / "summary.json"
    summary.write_text(
        json.dumps(
            {
                "world": asdict(params),
                "primitives": len(world.primitives),
                "map_resolution_m": resolution_m,
                "map_occupied_leaves": occupancy_map.num_occupied_leaves,
                "map_build_s": round(map_seconds, 3),
                "sensor_m": sensor_m.tolist(),
                "beams": int(len(dirs)),
                "returns": int(exact.hit.sum()),
                "median_abs_range_difference_world_vs_map_m": float(
                    np.median(np.abs(exact.range_m[both] - voxel.range_m[both]))
                ),
                "localization": _localize(world, output_dir, steps),
            },
            indent=2,
        )
    )
    steps.close()
    figures = tuple(output_dir / f"localization_{name}.png" for name in ("global", "trial1"))
    return DemoResult(output_dir, figure, summary, figures)


def _localize(world, output_dir: Path, steps) -> dict:
    """Survey the church, prepare the localization map, and localize two simulated flights in it:
    one from an unknown start (global), and the paper's trial 1 tracked from its takeoff pose."""
    import matplotlib.pyplot as plt

    from dronument.flight import simulate_flight
    from dronument.localization import GlobalLocalizer, truth_in_map
    from dronument.plotting import localization_figure
    from dronument.prepare import prepare_map
    from dronument.survey import TlsScanner, church_stations, simulate_survey
    from dronument.trajectory import paper_trial, plan

    scanner = TlsScanner(azimuth_step_deg=0.4, elevation_step_deg=0.4)
    survey = simulate_survey(world, church_stations(count=4, loft=True), scanner, seed=1, progress=False)
    lmap = prepare_map([survey], progress=False)
    steps.update()
    out: dict = {"survey_points": int(len(survey)), "map_points": int(len(lmap.points_m))}
    flights = {
        "global": (plan(np.array([[12.0, -6.5, 2.0], [14.0, -5.5, 2.4]]), 0.5, hover_s=[1.0, 4.0], yaw_rad=[2.5, 2.0]), False),
        "trial1": (paper_trial(1, world), True),
    }
    for name, (trajectory, from_start) in flights.items():
        flight = simulate_flight(world, trajectory, seed=3)
        truth = truth_in_map(flight, lmap.origin_shift_m)
        localizer = GlobalLocalizer(lmap, seed=0)
        if from_start:
            localizer.set_initial_pose(truth[1][0], truth[2][0], (0.1, 0.1, 0.05, 0.03))
        t0 = time.perf_counter()
        track = localizer.run(flight, progress=False)
        seconds = time.perf_counter() - t0
        err, yaw_err = track.errors(*truth)
        converged = track.status == 2
        first = int(np.argmax(converged)) if converged.any() else -1
        out[name] = {
            "start": "known takeoff pose" if from_start else "unknown (global)",
            "duration_s": round(flight.duration_s, 2),
            "converged_after_s": round(float(track.t_s[first] - track.t_s[0]), 2) if first >= 0 else None,
            "rmse_translation_m": float(np.sqrt(np.mean(err[converged] ** 2))) if first >= 0 else None,
            "rmse_yaw_deg": float(np.degrees(np.sqrt(np.mean(yaw_err[converged] ** 2)))) if first >= 0 else None,
            "max_translation_error_m": float(err[converged].max()) if first >= 0 else None,
            "max_yaw_error_deg": float(np.degrees(yaw_err[converged].max())) if first >= 0 else None,
            "realtime_factor": round(flight.duration_s / seconds, 1),
        }
        title = ("Global localization from an unknown start" if name == "global"
                 else "Paper trial 1, MCL tracking from the takeoff pose")
        fig = localization_figure(lmap.octree, track, truth, title=title)
        fig.savefig(output_dir / f"localization_{name}.png", dpi=110)
        plt.close(fig)
        steps.update()
    return out
