# SPDX-License-Identifier: BSD-3-Clause
"""Seeded kidnappings of the full pipeline in the church and in Freiburg building 079: how
soon the fused status stops claiming a fix, how soon the fused state is right again, and how
long it claims a fix while more than 1 m off.

    python bench/trust/kidnap.py [--seeds 50] [-o bench/trust/kidnap.json]

Each run (`kidnap_trial`): the pipeline tracks the vehicle from a known start over a random
1-2.5 m flight ending in a 6 s hover; then the vehicle is carried, unseen by its sensors, to the
start of another random flight (ending in a 15 s hover) flown by the same IMUs. The maps are
prepared from simulated surveys of each world (as in global_starts.py), never the worlds."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from dronument.eval.experiments import kidnap_trial
from global_starts import worlds
from tqdm.auto import tqdm


def summary(rows: list[dict]) -> dict:
    """Flagging over every run; recovery over the runs tracked (within 0.3 m) at the kidnap."""
    tracked = [r for r in rows if r["error_before_m"] is not None and r["error_before_m"] < 0.3]
    flagged = [r["flagged_after_s"] for r in rows if r["flagged_after_s"] is not None]
    recovered = [r["recovered_after_s"] for r in tracked if r["recovered_after_s"] is not None]
    return {
        "runs": len(rows),
        "median_carried_m": float(np.median([r["carried_m"] for r in rows])),
        "flagged_within_2s": sum(f <= 2.0 for f in flagged),
        "median_flagged_after_s": float(np.median(flagged)) if flagged else None,
        "max_flagged_after_s": max(flagged, default=None),
        "longest_wrong_claimed_s": max(r["wrong_claimed_s"] for r in rows),
        "wrong_claimed_over_1s_seeds": [r["seed"] for r in rows if r["wrong_claimed_s"] > 1.0],
        "not_tracked_before_seeds": [r["seed"] for r in rows if r not in tracked],
        "tracked_runs": len(tracked),
        "recovered_within_10s": sum(t <= 10.0 for t in recovered),
        "late_recovery_seeds": [
            r["seed"]
            for r in tracked
            if r["recovered_after_s"] is not None and r["recovered_after_s"] > 10.0
        ],
        "never_recovered_seeds": [r["seed"] for r in tracked if r["recovered_after_s"] is None],
        "median_recovered_after_s": float(np.median(recovered)) if recovered else None,
        "max_recovered_after_s": max(recovered, default=None),
        "median_realtime_factor": float(np.median([r["realtime_factor"] for r in rows])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("-o", "--output", type=Path, default=Path(__file__).with_suffix(".json"))
    args = parser.parse_args()
    out: dict = {"command": f"python bench/trust/kidnap.py --seeds {args.seeds}"}
    start = time.perf_counter()
    for name, world, lmap in worlds():
        rows = [
            kidnap_trial(world, lmap, seed)
            for seed in tqdm(range(args.seeds), desc=name, unit="run")
        ]
        out[name] = {"summary": summary(rows), "runs": rows}
        print(name, json.dumps(out[name]["summary"]), flush=True)
    out["seconds"] = time.perf_counter() - start
    args.output.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
