# SPDX-License-Identifier: BSD-3-Clause
"""OccupancyMap: the real building's facts, file round trips, queries and the two ray casters."""

from __future__ import annotations

import numpy as np
import pytest
from dronument import OccupancyMap


def test_geb079_known_facts(geb079_path):
    octree = OccupancyMap.load(geb079_path)
    assert octree.resolution_m == pytest.approx(0.08)
    assert octree.num_occupied_leaves == 143_729
    lo, hi = octree.bounds()
    np.testing.assert_allclose(lo, [-8.0, -7.5, -0.3], atol=0.5)
    np.testing.assert_allclose(hi, [31.0, 7.5, 2.8], atol=1.0)


@pytest.mark.parametrize("suffix", [".bt", ".ot"])
def test_geb079_round_trips(geb079_path, tmp_path, suffix):
    octree = OccupancyMap.load(geb079_path)
    path = octree.save(tmp_path / f"copy{suffix}")
    back = OccupancyMap.load(path)
    assert back.num_occupied_leaves == octree.num_occupied_leaves
    assert back.num_leaves == octree.num_leaves
    rng = np.random.default_rng(0)
    lo, hi = octree.bounds()
    probes = rng.uniform(lo, hi, size=(5000, 3))
    np.testing.assert_array_equal(back.occupancy(probes), octree.occupancy(probes))
    assert not (tmp_path / f"copy{suffix}.tmp").exists()


def test_occupancy_states():
    octree = OccupancyMap.from_points([[1.05, 1.05, 1.05]], resolution_m=0.1)
    octree.insert_free([[0.55, 0.55, 0.55]])
    states = octree.occupancy([[1.05, 1.05, 1.05], [0.55, 0.55, 0.55], [9.0, 9.0, 9.0]])
    assert states.tolist() == [1, 0, -1]
    np.testing.assert_allclose(octree.occupied_voxel_centers(), [[1.05, 1.05, 1.05]])


def test_insert_scan_clears_free_space():
    octree = OccupancyMap(0.1)
    octree.insert_scan([0.05, 0.05, 0.05], [[3.05, 0.05, 0.05]], max_range_m=10.0)
    assert octree.occupancy([[1.55, 0.05, 0.05], [3.05, 0.05, 0.05]]).tolist() == [0, 1]


def _agreement(octree, origins, seed, max_range_m):
    """Fast caster vs castRay on random directions: (both-hit fraction, hit/miss mismatch, hit
    gaps)."""
    dirs = np.random.default_rng(seed).normal(size=(len(origins), 3))
    fast = octree.cast_rays(origins, dirs, max_range_m)
    ref = octree.cast_rays(origins, dirs, max_range_m, method="octomap")
    both = fast.hit & ref.hit
    return (
        both.mean(),
        np.mean(fast.hit != ref.hit),
        np.linalg.norm(fast.hit_map[both] - ref.hit_map[both], axis=1),
    )


def test_fast_caster_agrees_with_castray_in_church(church_world, church_map):
    origins = np.random.default_rng(5).uniform([1, -8, 0.5], [29, 8, 12], size=(20000, 3))
    origins = origins[~church_world.contains(origins)][:8000]
    both, mismatch, gap = _agreement(church_map, origins, 5, 40.0)
    assert both > 0.8 and mismatch < 1e-3
    assert gap.max() <= np.sqrt(3) * 0.10 + 1e-9


def test_fast_caster_agrees_with_castray_in_real_building(geb079_path):
    octree = OccupancyMap.load(geb079_path)
    origins = np.random.default_rng(6).uniform([-7, -6.5, 0.2], [30, 6.5, 2.5], size=(10000, 3))
    origins = origins[octree.occupancy(origins) != 1]
    both, mismatch, gap = _agreement(octree, origins, 6, 30.0)
    assert both > 0.5 and mismatch < 2e-3
    assert np.mean(gap <= np.sqrt(3) * 0.08 + 1e-9) > 0.999


def test_shared_origin_equals_repeated_origins(church_map):
    dirs = np.random.default_rng(1).normal(size=(500, 3))
    origin = np.array([12.0, 1.0, 2.0])
    shared = church_map.cast_rays(origin, dirs, 25.0)
    repeated = church_map.cast_rays(np.repeat(origin[None], 500, axis=0), dirs, 25.0)
    np.testing.assert_array_equal(shared.range_m, repeated.range_m)
    assert np.isinf(shared.range_m[~shared.hit]).all()
    assert np.isnan(shared.hit_map[~shared.hit]).all()


def test_distance_field_matches_occupied_voxels(church_map):
    field, origin = church_map.distance_field()
    states, origin2 = church_map.grid_states()
    np.testing.assert_array_equal(origin, origin2)
    assert field.shape == states.shape
    assert np.all(field[states == 2] == 0.0)
    assert np.all(field[states != 2] >= church_map.resolution_m - 1e-6)
