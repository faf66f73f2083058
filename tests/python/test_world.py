# SPDX-License-Identifier: BSD-3-Clause
"""Worlds: exact ray casts, the procedural church and its voxelization."""

from __future__ import annotations

import dronument
import numpy as np
import pytest
from conftest import box_room_primitives, near_solid


def box_room() -> dronument.World:
    return dronument.World(box_room_primitives(), "room")


def test_box_room_scan_is_analytic():
    room = box_room()
    origin = np.array([3.0, 2.0, 1.5])
    angles = np.linspace(-np.pi, np.pi, 800, endpoint=False)
    dirs = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1)
    with np.errstate(divide="ignore"):
        tx = np.where(dirs[:, 0] > 0, (10 - origin[0]) / dirs[:, 0], -origin[0] / dirs[:, 0])
        ty = np.where(dirs[:, 1] > 0, (6 - origin[1]) / dirs[:, 1], -origin[1] / dirs[:, 1])
    expected = np.minimum(np.abs(tx), np.abs(ty))
    hits = room.cast_rays(origin, dirs, 50.0)
    np.testing.assert_allclose(hits.range_m, expected, atol=1e-9)
    np.testing.assert_allclose(hits.hit_map, origin + expected[:, None] * dirs, atol=1e-9)


def test_church_is_deterministic_and_seeded():
    a, b, c = dronument.church(seed=7), dronument.church(seed=7), dronument.church(seed=8)
    assert a.labels() == b.labels()
    bounds = lambda w: np.array([np.concatenate(p.bounds()) for p in w.primitives])  # noqa: E731
    np.testing.assert_array_equal(bounds(a), bounds(b))
    assert a.labels() != c.labels() or not np.array_equal(bounds(a), bounds(c))


def test_church_parts_and_size(church_world):
    labels = church_world.labels()
    for part in (
        "vault",
        "apse",
        "apse dome",
        "pillar",
        "pew",
        "altar",
        "choir loft",
        "facade",
        "wall",
    ):
        assert part in labels, part
    lo, hi = church_world.bounds()
    assert 10.0 <= hi[2] <= 20.0
    longer = dronument.church(nave_length_m=40.0)
    assert longer.bounds()[1][0] == pytest.approx(hi[0] + 10.0)


def test_church_vault_floor_and_door(church_world):
    up = church_world.cast_rays([15.3, 0.0, 2.0], [[0, 0, 1], [0, 0, -1], [-1, 0, 0]], 100.0)
    assert up.range_m[0] == pytest.approx(13.0)  # crown at 10 m + 5 m radius
    assert up.range_m[1] == pytest.approx(2.0)
    # The west door is open: looking out of it along the centre line there is no return.
    out = church_world.cast_rays([2.0, 0.0, 1.5], [[-1, 0, 0]], 100.0)
    assert not out.hit[0]


def test_contains_and_voxelize(church_world, church_map):
    pillar_base = np.array([[5.0, 5.3, 0.2]])
    assert church_world.contains(pillar_base).all()
    assert church_map.occupancy(pillar_base)[0] == 1
    assert not church_world.contains([[15.0, 0.0, 3.0]]).any()
    assert (
        church_map.occupancy([[15.0, 0.0, 3.0]])[0] == -1
    )  # the voxelized world knows no free space
    # Surface voxels never lie farther than a voxel diagonal from a solid.
    centers = church_map.occupied_voxel_centers()
    sample = centers[np.random.default_rng(0).choice(len(centers), 3000, replace=False)]
    assert near_solid(church_world, sample, 0.05).mean() > 0.995


def test_world_and_map_ranges_agree(church_world, church_map):
    angles = np.linspace(-np.pi, np.pi, 800, endpoint=False)
    dirs = np.stack([np.cos(angles), np.sin(angles), np.full_like(angles, 0.03)], axis=1)
    exact = church_world.cast_rays([12.3, -1.7, 2.5], dirs, 25.0)
    voxel = church_map.cast_rays([12.3, -1.7, 2.5], dirs, 25.0)
    both = exact.hit & voxel.hit
    assert both.mean() > 0.9
    gap = exact.range_m[both] - voxel.range_m[both]
    assert gap.min() >= -1e-9  # voxels cover the solids they touch
    assert np.median(gap) < 0.05
