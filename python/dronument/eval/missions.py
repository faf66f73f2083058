# SPDX-License-Identifier: BSD-3-Clause
"""Documentation missions as experiments: a mission spec flown with many seeds (people walking
the nave, the chandeliers' ropes in place) on a Dask cluster, each flight evaluated against the
world's truth, and the campaign's worst figures (``mission.json``): per object the lowest
coverage, the coarsest sampling distance and steepest incidence of what was documented, the
lowest overlap; collisions, entries into space the camera had not seen free, planning time, and
the mission time beside its lower bound."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np

from dronument.mission.api import default_spec_path, load_spec, mission_from_spec
from dronument.mission.record import evaluate, write_record


def fly_one(spec: dict[str, Any], seed: int, people: int, output: Optional[str] = None) -> dict:
    """Plan and fly `spec` with `seed`; the evaluation row (an 'error' row when it failed).
    `output`: write the full record (shots, renders, figures) there."""
    try:
        mission = mission_from_spec(spec)
        run = mission.fly(seed=seed, people=people)
        shift = np.asarray(mission.lmap.origin_shift_m, np.float64)
        if output is not None:
            return write_record(Path(output), run, mission.world, shift)
        return evaluate(run, mission.world, shift)
    except Exception as error:  # one bad flight must not lose the others
        return {"seed": seed, "error": f"{type(error).__name__}: {error}"}


def run_missions(
    spec: dict[str, Any],
    seeds: Sequence[int],
    people: int = 4,
    workers: int = 2,
    scheduler: Optional[str] = None,
    record_dir: Optional[Path] = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Fly `spec` once per seed on a local Dask cluster of `workers` processes (or at
    `scheduler`; `workers` 0: here, in order). The first seed writes its full record into
    `record_dir` when given."""
    from tqdm.auto import tqdm

    seeds = list(seeds)
    outputs = [
        str(record_dir) if (record_dir is not None and k == 0) else None for k in range(len(seeds))
    ]
    if workers == 0 and scheduler is None:
        return [
            fly_one(spec, s, people, o)
            for s, o in tqdm(list(zip(seeds, outputs)), desc="missions", disable=not progress)
        ]
    if workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ImportError("mission campaigns need Dask: pip install 'dask[distributed]'") from None
    from dronument.eval.campaign import local_cluster

    cluster = local_cluster(workers) if scheduler is None else None
    rows: list[Optional[dict[str, Any]]] = [None] * len(seeds)
    try:
        with Client(cluster if cluster is not None else scheduler) as client:
            futures = {
                client.submit(fly_one, spec, s, people, o, key=f"mission-{s}"): i
                for i, (s, o) in enumerate(zip(seeds, outputs))
            }
            for future in tqdm(
                as_completed(futures), total=len(futures), desc="missions", disable=not progress
            ):
                rows[futures[future]] = future.result()
    finally:
        if cluster is not None:
            cluster.close()
    return [r for r in rows if r is not None]


def summarize(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The campaign's worst figures, in the shape of one mission's ``mission.json``."""
    ok = [r for r in rows if "error" not in r]
    errors = [r for r in rows if "error" in r]
    objects: dict[str, dict[str, Any]] = {}
    for r in ok:
        for o in r["objects"]:
            e = objects.setdefault(
                o["name"],
                {
                    "name": o["name"],
                    "technique": o["technique"],
                    "coverage": [],
                    "gsd": [],
                    "inc": [],
                    "shots": [],
                    "overlap": [],
                    "overlap_required": o["overlap_required"],
                },
            )
            e["coverage"].append(o["coverage"])
            e["gsd"].append(o["gsd_mm_per_px"] if o["gsd_mm_per_px"] is not None else np.inf)
            e["inc"].append(
                o["max_incidence_deg"] if o["max_incidence_deg"] is not None else np.inf
            )
            e["shots"].append(o["shots"])
            if o["overlap_min"] is not None:
                e["overlap"].append(o["overlap_min"])

    def worst(e: dict[str, Any]) -> dict[str, Any]:
        return {
            "name": e["name"],
            "technique": e["technique"],
            "coverage": round(min(e["coverage"]), 4),
            "coverage_median": round(float(np.median(e["coverage"])), 4),
            "gsd_mm_per_px": round(max(e["gsd"]), 4),
            "max_incidence_deg": round(max(e["inc"]), 2),
            "shots": int(min(e["shots"])),
            "overlap_min": round(min(e["overlap"]), 3) if e["overlap"] else None,
            "overlap_required": e["overlap_required"],
        }

    flight = [r["flight_s"] for r in ok]
    return {
        "objects": [worst(e) for e in objects.values()],
        "collisions": int(sum(r["collisions"] for r in ok)),
        "unseen_space_entries": int(sum(r["unseen_space_entries"] for r in ok)),
        "planning_s": round(max((r["planning_s"] for r in ok), default=0.0), 3),
        "flight_s": round(max(flight, default=0.0), 1),
        "flight_s_median": round(float(np.median(flight)), 1) if flight else None,
        "lower_bound_s": round(max((r["lower_bound_s"] for r in ok), default=0.0), 1),
        "landed": int(sum(bool(r["landed"]) for r in ok)),
        "aborted": [r["seed"] for r in ok if r["aborted"]],
        "skipped": {str(r["seed"]): r["skipped"] for r in ok if r["skipped"]},
        "cuts": int(sum(r["cuts"] for r in ok)),
        "repairs": int(sum(r["repairs"] for r in ok)),
        "missions": len(rows),
        "errors": [f"seed {r['seed']}: {r['error']}" for r in errors],
    }


def write_missions(
    output: Path, rows: Sequence[dict[str, Any]], command: str, spec_path: str
) -> dict:
    """DIR/mission.json: the worst figures over the seeds, the command and every flight's row."""
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    data = {"command": command, "spec": spec_path, **summarize(rows), "runs": list(rows)}
    tmp = output / "mission.json.tmp"
    tmp.write_text(json.dumps(data, indent=2, default=float) + "\n")
    tmp.replace(output / "mission.json")
    return data


__all__ = [
    "default_spec_path",
    "fly_one",
    "load_spec",
    "run_missions",
    "summarize",
    "write_missions",
]
