#!/usr/bin/env python3
# SPDX-License-Identifier: BSD-3-Clause
"""Cast a lidar scan in the default church: exact world, fast octree caster, OctoMap castRay.

python examples/raycast_church.py [--seed 0] [--resolution 0.1]
"""

from __future__ import annotations

import argparse
import time

import dronument
import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--resolution", type=float, default=0.1)
    args = parser.parse_args()

    world = dronument.church(seed=args.seed)
    octree = world.voxelize(args.resolution)
    octree.prepare_fast_queries()
    sensor_m = np.array([12.3, -1.7, 2.5])
    angles = np.linspace(-np.pi, np.pi, 800, endpoint=False)
    directions = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)

    for label, cast in [
        ("world (exact)", lambda: world.cast_rays(sensor_m, directions, 25.0)),
        ("octree, fast", lambda: octree.cast_rays(sensor_m, directions, 25.0)),
        ("octree, castRay", lambda: octree.cast_rays(sensor_m, directions, 25.0, method="octomap")),
    ]:
        cast()  # warm-up: first-touch page faults
        t0 = time.perf_counter()
        hits = cast()
        elapsed = time.perf_counter() - t0
        print(
            f"{label:<16} {hits.hit.sum():4d} returns, median range {np.median(hits.range_m[hits.hit]):6.3f} m, "
            f"{elapsed * 1e3:7.2f} ms"
        )


if __name__ == "__main__":
    main()
