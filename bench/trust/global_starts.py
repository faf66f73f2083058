# SPDX-License-Identifier: BSD-3-Clause
"""Seeded global starts in the church and in Freiburg building 079, with the ambiguity check
on and off: how often the estimate is right 10 s after the first scan, and how often the MCL
says "converged" while more than 1 m off.

    python bench/trust/global_starts.py [--seeds 100] [-o bench/trust/global_starts.json]

Each run: a random 1-2.5 m flight from a uniform start in the map's flight space, ending in a
10 s hover (`global_start_trial`, after_s=10, end_hover_s=10). The maps are prepared from
simulated surveys of each world (church: 4 stations and the loft; geb079: 20 free-space
stations), never the worlds themselves. geb079.bt comes from DRONUMENT_DATA/octomap or Debian's
liboctomap-dev documentation."""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import dronument
import numpy as np
from dronument.eval.experiments import church_survey_map, global_start_trial
from dronument.localization import LocalizerSettings
from dronument.map import OccupancyMap, prepare_map
from dronument.sim import TlsScanner, free_space_stations, simulate_survey
from dronument.sim.world import ChurchParams, church
from tqdm.auto import tqdm

DEBIAN_GEB079 = Path("/usr/share/doc/liboctomap-dev/examples/data/geb079.bt")


def geb079_path() -> Path:
    data = os.environ.get("DRONUMENT_DATA")
    candidates = [Path(data) / "octomap" / "geb079.bt"] if data else []
    here = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "octomap" / "geb079.bt"
    for candidate in [*candidates, here, DEBIAN_GEB079]:
        if candidate.is_file():
            return candidate
    raise FileNotFoundError("geb079.bt not found: set DRONUMENT_DATA or install liboctomap-dev")


def worlds():
    world = church(ChurchParams(seed=0))
    yield "church", world, church_survey_map(world)
    octree = OccupancyMap.load(str(geb079_path()))
    world = dronument.World.from_map(octree, "geb079")
    scanner = TlsScanner(azimuth_step_deg=0.4, elevation_step_deg=0.4)
    survey = simulate_survey(
        world, free_space_stations(octree, count=20, seed=0), scanner, seed=1, progress=False
    )
    yield "geb079", world, prepare_map([survey], progress=False)


def summary(rows: list[dict]) -> dict:
    wrong = [r for r in rows if r["converged_wrong"] > 0]
    return {
        "runs": len(rows),
        "success_10s": float(np.mean([r["success"] for r in rows])),
        "converged_while_wrong_runs": len(wrong),
        "converged_while_wrong_seeds": [r["seed"] for r in wrong],
        "longest_converged_while_wrong_s": max((r["converged_wrong_s"] for r in rows), default=0.0),
        "runs_with_ambiguous": sum(r["ambiguous"] > 0 for r in rows),
        "median_converged_after_s": float(
            np.median([r["converged_after_s"] for r in rows if r["converged_after_s"] is not None])
        ),
        "median_realtime_factor": float(np.median([r["realtime_factor"] for r in rows])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("-o", "--output", type=Path, default=Path(__file__).with_suffix(".json"))
    args = parser.parse_args()
    out: dict = {"command": f"python bench/trust/global_starts.py --seeds {args.seeds}"}
    for name, world, lmap in worlds():
        for check in (True, False):
            settings = LocalizerSettings(check_ambiguity=check)
            t0 = time.perf_counter()
            rows = [
                global_start_trial(world, lmap, seed, settings, after_s=10.0, end_hover_s=10.0)
                for seed in tqdm(range(args.seeds), desc=f"{name} check={check}")
            ]
            key = f"{name}.{'checked' if check else 'unchecked'}"
            out[key] = {**summary(rows), "wall_s": time.perf_counter() - t0, "rows": rows}
            print(key, {k: v for k, v in out[key].items() if k != "rows"}, flush=True)
    args.output.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
