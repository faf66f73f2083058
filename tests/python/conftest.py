# SPDX-License-Identifier: BSD-3-Clause
"""Shared fixtures: where the real third-party data lives, and skips when it does not."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DEBIAN_GEB079 = Path("/usr/share/doc/liboctomap-dev/examples/data/geb079.bt")


def data_dir() -> Path | None:
    """$DRONUMENT_DATA, else ../shared/data beside the source tree, else None."""
    for candidate in (os.environ.get("DRONUMENT_DATA"), ROOT.parent / "shared" / "data"):
        if candidate and Path(candidate).is_dir():
            return Path(candidate)
    return None


@pytest.fixture(scope="session")
def shared_data() -> Path:
    path = data_dir()
    if path is None:
        pytest.skip("shared data not found: set DRONUMENT_DATA or place it at ../shared/data")
    return path


@pytest.fixture(scope="session")
def geb079_path() -> Path:
    path = data_dir()
    for candidate in ([path / "octomap" / "geb079.bt"] if path else []) + [DEBIAN_GEB079]:
        if candidate.is_file():
            return candidate
    pytest.skip("geb079.bt not found (set DRONUMENT_DATA or install liboctomap-dev)")


@pytest.fixture(scope="session")
def church_world():
    import dronument

    return dronument.church()


@pytest.fixture(scope="session")
def church_map(church_world):
    octree = church_world.voxelize(0.10)
    octree.prepare_fast_queries()
    return octree


@pytest.fixture(scope="session")
def church_lmap(church_world):
    """The church's localization map from its simulated TLS survey (world != map)."""
    from dronument.eval.experiments import church_survey_map

    return church_survey_map(church_world)


@pytest.fixture(scope="session")
def paper_runs(church_world, church_lmap):
    """The paper's three trials localized from the takeoff pose: the demo's very experiment."""
    from dronument.eval.experiments import tracking_trial

    return {n: tracking_trial(church_world, church_lmap, n) for n in (1, 2, 3)}


def near_solid(world, points, reach_m: float):
    """True where some point of the 3 x 3 x 3 lattice of step `reach_m` around a point lies in a
    solid."""
    import numpy as np

    offsets = (
        np.array([[i, j, k] for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)]) * reach_m
    )
    near = np.zeros(len(points), bool)
    for offset in offsets:
        near |= world.contains(points + offset)
    return near


#: The closed 10 x 6 x 4 m room of the world and flight tests: walls 0.2 m thick, inner faces at
#: x = 0, 10; y = 0, 6; z = 0, 4 (the same room as tests/cpp/rooms.hpp).
ROOM_WALLS = [
    ([-0.2, -0.2, -0.2], [10.2, 6.2, 0.0]),
    ([-0.2, -0.2, 4.0], [10.2, 6.2, 4.2]),
    ([-0.2, -0.2, 0.0], [0.0, 6.2, 4.0]),
    ([10.0, -0.2, 0.0], [10.2, 6.2, 4.0]),
    ([0.0, -0.2, 0.0], [10.0, 0.0, 4.0]),
    ([0.0, 6.0, 0.0], [10.0, 6.2, 4.0]),
]


def box_room_primitives(label: str = ""):
    """The room's six walls as box primitives."""
    from dronument.sim import Primitive

    return [Primitive.box(lo, hi, label) for lo, hi in ROOM_WALLS]
