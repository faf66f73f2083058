# SPDX-License-Identifier: BSD-3-Clause
"""The main job on the embedded default world: build the church, map it, cast a scan, draw it."""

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
    steps = tqdm(total=4, desc="demo", unit="step")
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
            },
            indent=2,
        )
    )
    steps.update()
    steps.close()
    return DemoResult(output_dir, figure, summary)
