# SPDX-License-Identifier: BSD-3-Clause
"""False fixes inside the localizer in closed-loop flight, and the supervisor's answer.

    python bench/trust/false_fix.py [--seeds 20] [--nominal 20] [-o bench/trust/false_fix.json]

Each run flies the paper's trial 1 in the church (3 people walking, dust) under the closed loop;
14 s after the reference's start every stage of the localizer (the fused filter, the inertial
navigator, the MCL particles and each stage's newest estimate) jumps `size` m in a horizontal
direction drawn from the seed: the `false_fix` fault drill, a wrong relocalization that all of
them take. The MCL then agrees with the fused state, so the supervisor's MCL-against-fused check
stays quiet; only the fit of the scans at the fused pose can show the fault.

Per run: when the fused status first says "diverged" (`flagged_after_s`), how long it says so,
when the fused state is back within 0.3 m with a local fix for good (`recovered_after_s`), the
longest stretch in which it claims a fix (local or global) while more than 0.5 m off
(`wrong_claimed_s`), the supervisor's first and final reactions, how often a landing held level
on the estimate in doubt, how far its spot lay from the vehicle at the reaction, the least
clearance of the true path (less the guard radius), collisions. The nominal flights (the fault
campaign's first ones: trials 1-3 in turn, a 2 m/s gust every fourth) count how often a healthy
flight is flagged diverged."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from dronument import church
from dronument.eval.experiments import church_survey_map, longest_run_s, settled_after_s
from dronument.eval.faults import Fault, Scenario, fly_scenario
from tqdm.auto import tqdm

SIZES_M = (1.0, 2.0)
ONSET_S = 14.0
WRONG_M = 0.5


def direction(seed: int) -> tuple[float, float, float]:
    heading = float(np.random.default_rng(seed).uniform(-math.pi, math.pi))
    return (math.cos(heading), math.sin(heading), 0.0)


def false_fix_row(world, lmap, size_m: float, seed: int) -> dict:
    fault = Fault("false_fix", onset_s=ONSET_S, size=size_m, direction=direction(seed))
    scenario = Scenario(f"false_fix_{size_m:g}m", fault, "warn", ("estimate_diverged",), 2.0)
    run = fly_scenario(world, lmap, scenario, seed=seed)
    r, onset = run.result, run.onset_t_s
    after = r.t_s >= onset
    t = r.t_s[after] - onset
    status = np.array(r.fused_status_names())[after]
    err = r.fused_error_m[after]
    diverged = np.flatnonzero(status == "diverged")
    fine = (err < 0.3) & (status == "local")
    # The longest stretch claiming a fix (local or global) while more than 0.5 m off.
    wrong = np.isin(status, ["local", "global"]) & (err > WRONG_M)
    row = run.row
    return {
        "size_m": size_m,
        "seed": seed,
        "direction": [round(v, 4) for v in direction(seed)],
        "flagged_after_s": float(t[diverged[0]]) if len(diverged) else None,
        "diverged_s": round(len(diverged) * 0.01, 2),
        "recovered_after_s": settled_after_s(t, fine),
        "max_error_m": float(np.nanmax(err)),
        "wrong_claimed_s": round(longest_run_s(t, wrong), 2),
        "reaction": row["reaction"],
        "final_reaction": row["final_reaction"],
        "landing_holds": row["landing_holds"],
        "landing_moved_m": row["landing_moved_m"],
        "min_clearance_m": row["min_clearance_m"],
        "collision": row["collision"],
        "end": row["end"],
    }


def nominal_row(world, lmap, i: int) -> dict:
    scenario = Scenario("nominal", None, trial=1 + i % 3, gust_mps=2.0 if i % 4 == 0 else 0.0)
    run = fly_scenario(world, lmap, scenario, seed=i)
    status = np.array(run.result.fused_status_names())
    return {
        "seed": i,
        "trial": scenario.trial,
        "diverged_s": round(float(np.sum(status == "diverged")) * 0.01, 2),
        "reactions": [a for _, a in run.row["reactions"]],
        "false_alarm": run.row["false_alarm"],
        "collision": run.row["collision"],
    }


def summary(rows: list[dict]) -> dict:
    flagged = [r["flagged_after_s"] for r in rows if r["flagged_after_s"] is not None]
    recovered = [r["recovered_after_s"] for r in rows if r["recovered_after_s"] is not None]
    reactions: dict[str, int] = {}
    for r in rows:
        reactions[r["reaction"]] = reactions.get(r["reaction"], 0) + 1
    return {
        "runs": len(rows),
        "flagged_diverged": len(flagged),
        "median_flagged_after_s": float(np.median(flagged)) if flagged else None,
        "max_flagged_after_s": max(flagged, default=None),
        "recovered_within_3s": sum(v <= 3.0 for v in recovered),
        "median_recovered_after_s": float(np.median(recovered)) if recovered else None,
        "max_recovered_after_s": max(recovered, default=None),
        "not_recovered_seeds": [r["seed"] for r in rows if r["recovered_after_s"] is None],
        "longest_wrong_claimed_s": max(r["wrong_claimed_s"] for r in rows),
        "median_wrong_claimed_s": float(np.median([r["wrong_claimed_s"] for r in rows])),
        "first_reactions": reactions,
        "max_landing_moved_m": max(
            (r["landing_moved_m"] for r in rows if r["landing_moved_m"] is not None), default=None
        ),
        "min_clearance_m": min(r["min_clearance_m"] for r in rows),
        "collisions": sum(bool(r["collision"]) for r in rows),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--nominal", type=int, default=20)
    ap.add_argument("-o", "--output", default=str(Path(__file__).with_name("false_fix.json")))
    args = ap.parse_args()
    world = church()
    lmap = church_survey_map(world)
    t0 = time.perf_counter()
    out: dict = {"onset_s": ONSET_S, "sizes_m": list(SIZES_M), "false_fix": {}}
    for size in SIZES_M:
        rows = [
            false_fix_row(world, lmap, size, s)
            for s in tqdm(range(args.seeds), desc=f"false fix {size:g} m")
        ]
        out["false_fix"][f"{size:g}m"] = {"summary": summary(rows), "rows": rows}
    nominal = [nominal_row(world, lmap, i) for i in tqdm(range(args.nominal), desc="nominal")]
    out["nominal"] = {
        "flights": len(nominal),
        "flagged_diverged": sum(r["diverged_s"] > 0 for r in nominal),
        "false_alarms": sum(bool(r["false_alarm"]) for r in nominal),
        "collisions": sum(bool(r["collision"]) for r in nominal),
        "rows": nominal,
    }
    out["seconds"] = round(time.perf_counter() - t0, 1)
    Path(args.output).write_text(json.dumps(out, indent=1) + "\n")
    for size, block in out["false_fix"].items():
        print(size, json.dumps(block["summary"]))
    print("nominal", {k: v for k, v in out["nominal"].items() if k != "rows"})


if __name__ == "__main__":
    main()
