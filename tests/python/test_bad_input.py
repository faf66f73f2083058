# SPDX-License-Identifier: BSD-3-Clause
"""Bad input gives an exception naming the problem, never a crash or a half-written file."""

from __future__ import annotations

import dronument
import numpy as np
import pytest
from dronument import OccupancyMap


@pytest.fixture(scope="module")
def small_map():
    return OccupancyMap.from_points([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], resolution_m=0.1)


def test_missing_file():
    with pytest.raises(FileNotFoundError, match="no octree file"):
        OccupancyMap.load("/nonexistent/map.bt")


def test_wrong_extension(tmp_path):
    path = tmp_path / "map.pcd"
    path.write_text("x")
    with pytest.raises(ValueError, match=".bt or .ot"):
        OccupancyMap.load(path)


@pytest.mark.parametrize(
    "content", [b"", b"hello world\n", b"# Octomap OcTree binary file\nid OcTree\n"]
)
def test_not_an_octree(tmp_path, content):
    path = tmp_path / "junk.bt"
    path.write_bytes(content)
    with pytest.raises(ValueError):
        OccupancyMap.load(path)


def test_truncated_real_file(geb079_path, tmp_path):
    data = geb079_path.read_bytes()
    for fraction in (0.2, 0.5, 0.9, 0.999):
        path = tmp_path / "cut.bt"
        path.write_bytes(data[: int(len(data) * fraction)])
        with pytest.raises(ValueError, match="truncated or corrupt"):
            OccupancyMap.load(path)


def test_other_octree_type_is_rejected(tmp_path):
    path = tmp_path / "color.ot"
    path.write_bytes(b"# Octomap OcTree file\nid ColorOcTree\nsize 1\nres 0.1\ndata\n" + b"\0" * 16)
    with pytest.raises(ValueError, match="ColorOcTree"):
        OccupancyMap.load(path)


def test_save_into_missing_folder(small_map, tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        small_map.save(tmp_path / "missing" / "map.bt")
    with pytest.raises(ValueError, match=".bt or .ot"):
        small_map.save(tmp_path / "map.txt")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "origins, directions, message",
    [
        (np.zeros((2, 2)), np.ones((2, 3)), r"origins_m must have shape"),
        (np.zeros(3), np.ones((4, 2)), r"directions must have shape"),
        (np.zeros(3), np.ones((0, 3)), r"directions is empty"),
        (np.zeros(3), np.array([["a", "b", "c"]]), r"numeric array"),
        (np.array([0.0, np.nan, 0.0]), np.ones((1, 3)), r"origins_m has a non-finite value"),
        (np.zeros(3), np.array([[1.0, 0.0, np.inf]]), r"directions has a non-finite value"),
        (np.zeros(3), np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), r"directions row 1 is zero"),
        (np.zeros((3, 3)), np.ones((2, 3)), r"as many rows as directions"),
    ],
)
@pytest.mark.parametrize("method", ["fast", "octomap"])
def test_bad_rays(small_map, origins, directions, message, method):
    with pytest.raises(ValueError, match=message):
        small_map.cast_rays(origins, directions, 5.0, method=method)


@pytest.mark.parametrize("max_range", [0.0, -1.0, np.nan, np.inf])
def test_bad_range(small_map, max_range):
    with pytest.raises(ValueError, match="max_range_m must be a positive finite number"):
        small_map.cast_rays(np.zeros(3), np.ones((1, 3)), max_range)


def test_unknown_method(small_map):
    with pytest.raises(ValueError, match="unknown ray casting method"):
        small_map.cast_rays(np.zeros(3), np.ones((1, 3)), 5.0, method="magic")


def test_bad_resolution_and_points():
    with pytest.raises(ValueError, match="resolution_m"):
        OccupancyMap(0.0)
    with pytest.raises(ValueError, match="resolution_m"):
        OccupancyMap(-0.1)
    octree = OccupancyMap(0.1)
    with pytest.raises(ValueError, match="outside the octree's addressable volume"):
        octree.insert_occupied([[1e7, 0.0, 0.0]])
    with pytest.raises(ValueError, match="non-finite"):
        octree.occupancy([[0.0, np.nan, 0.0]])


def test_empty_map_cannot_cast():
    with pytest.raises(ValueError, match="empty"):
        OccupancyMap(0.1).cast_rays(np.zeros(3), np.ones((1, 3)), 5.0)


def test_bad_world_input():
    with pytest.raises(ValueError, match="unknown church parameter"):
        dronument.church(towers=2)
    with pytest.raises(ValueError, match="bays"):
        dronument.church(bays=1)
    with pytest.raises(ValueError, match="nave_height_m"):
        dronument.church(nave_height_m=5.0)
    with pytest.raises(ValueError, match="at least one primitive"):
        dronument.World([])
    with pytest.raises(ValueError, match="max > min"):
        dronument.sim.Primitive.box([0, 0, 0], [1, -1, 1])
