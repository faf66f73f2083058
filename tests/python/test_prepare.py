# SPDX-License-Identifier: BSD-3-Clause
"""Map preparation on real and simulated surveys, the map file, and its failures."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import near_solid
from dronument.cli import app
from dronument.io import Cloud
from dronument.map import LocalizationMap, PrepareParams, prepare_map
from dronument.sim import TlsScanner, church_stations, simulate_survey
from typer.testing import CliRunner

SCANNER = TlsScanner(azimuth_step_deg=0.4, elevation_step_deg=0.4)


@pytest.fixture(scope="module")
def church_survey(church_world) -> Cloud:
    return simulate_survey(church_world, church_stations(count=4), SCANNER, seed=1, progress=False)


@pytest.fixture(scope="module")
def church_prepared(church_survey) -> LocalizationMap:
    return prepare_map([church_survey], progress=False)


def test_pump_room_e57_becomes_a_map_with_its_bounds(shared_data, tmp_path):
    source = shared_data / "e57" / "pumpAVisualReferenceImage.e57"
    prepared = prepare_map([source], progress=False)
    lo, hi = prepared.octree.occupied_bounds()
    np.testing.assert_allclose(hi - lo, [4.6, 4.5, 3.7], atol=0.3)
    assert prepared.sources[0]["points"] == 155_201 and len(prepared.sources[0]["sha256"]) == 64
    assert prepared.octree.occupancy([[0.0, -1.5, 0.0]])[0] == 0  # between scanner and walls: free
    back = LocalizationMap.load(prepared.save(tmp_path / "pump.dmap"))
    np.testing.assert_array_equal(back.points_m, prepared.points_m)


def test_geb079_round_trips_through_the_map_file(geb079_path, tmp_path):
    prepared = prepare_map([geb079_path], PrepareParams(granularity_m=0.08), progress=False)
    path = prepared.save(tmp_path / "geb079.dmap")
    back = LocalizationMap.load(path)
    np.testing.assert_array_equal(back.points_m, prepared.points_m)
    np.testing.assert_array_equal(back.ground_mask, prepared.ground_mask)
    np.testing.assert_array_equal(back.ground_normal, prepared.ground_normal)
    assert back.metadata() == prepared.metadata()
    assert back.octree.num_leaves == prepared.octree.num_leaves
    probes = np.random.default_rng(0).uniform(*prepared.octree.bounds(), size=(20000, 3))
    np.testing.assert_array_equal(back.octree.occupancy(probes), prepared.octree.occupancy(probes))
    lo, hi = back.octree.occupied_bounds()
    np.testing.assert_allclose(lo, [-8.0, -7.5, -0.3], atol=0.6)
    np.testing.assert_allclose(hi, [31.0, 7.5, 2.8], atol=1.0)


def test_church_survey_map_lies_on_the_world(church_world, church_prepared):
    octree = church_prepared.octree
    centers = octree.occupied_voxel_centers()
    sample = centers[np.random.default_rng(0).choice(len(centers), 5000, replace=False)]
    assert near_solid(church_world, sample, 0.10).mean() > 0.98  # within one voxel of a solid
    assert church_prepared.stats["ground_points"] > 0
    assert abs(church_prepared.ground_z(15.0, 0.0)) < 0.03  # the floor is z = 0


def _pew_seat_center(world) -> np.ndarray:
    seats = [
        p
        for p in world.primitives
        if p.label == "pew"
        and abs(p.bounds()[0][2] - 0.40) < 1e-9
        and abs(p.bounds()[1][2] - 0.47) < 1e-9
    ]
    lo, hi = seats[len(seats) // 2].bounds()
    return 0.5 * (np.asarray(lo) + np.asarray(hi))


def test_shadows_stay_unknown_until_ground_injection_fills_the_floor(
    church_world, church_survey, church_prepared
):
    x, y, _ = _pew_seat_center(church_world)
    under_pew = [x, y, church_prepared.ground_z(x, y)]  # the floor voxel under a seat
    pillar_core = np.array([[5.0, 5.3, 3.0]])
    bare = prepare_map([church_survey], PrepareParams(ground_injection=False), progress=False)
    assert bare.octree.occupancy([under_pew])[0] == -1  # shadowed by the seat: never seen
    assert church_prepared.octree.occupancy([under_pew])[0] == 1  # the injected floor
    assert (
        church_prepared.octree.occupancy(pillar_core)[0] == -1
    )  # inside a pillar: unknown, not free
    assert church_prepared.octree.occupancy([[15.0, 0.0, 3.0]])[0] == 0  # the open nave: free


def test_georeferenced_surveys_are_shifted(church_survey):
    offset = np.array([500_000.0, 5_500_000.0, 200.0])
    small = church_survey.select(np.arange(len(church_survey)) % 10 == 0)
    local = prepare_map([small], progress=False)
    geo = prepare_map([small.shifted(-offset)], progress=False)
    assert np.linalg.norm(geo.origin_shift_m - offset) < 100.0
    # The same map, up to the rounding noise of coordinates near 5e6 m (ties between equally
    # near neighbours then break differently): compare occupancy voxel by voxel.
    centers = local.octree.occupied_voxel_centers()
    agree = geo.octree.occupancy(centers + offset - geo.origin_shift_m) == 1
    assert agree.mean() > 0.99


def test_survey_is_deterministic(church_world):
    a = simulate_survey(
        church_world,
        church_stations(count=1),
        TlsScanner(azimuth_step_deg=2, elevation_step_deg=2),
        seed=3,
        progress=False,
    )
    b = simulate_survey(
        church_world,
        church_stations(count=1),
        TlsScanner(azimuth_step_deg=2, elevation_step_deg=2),
        seed=3,
        progress=False,
    )
    np.testing.assert_array_equal(a.points, b.points)
    ranges = np.linalg.norm(a.points - a.station_origins_m[0], axis=1)
    assert ranges.min() >= 0.0 and ranges.max() <= 120.0


def test_bad_input():
    with pytest.raises(ValueError, match="granularity_m"):
        PrepareParams(granularity_m=0.0)
    with pytest.raises(ValueError, match="granularity_m"):
        PrepareParams(granularity_m=-0.1)
    with pytest.raises(ValueError, match="no survey"):
        prepare_map([], progress=False)
    with pytest.raises(ValueError, match="too few"):
        prepare_map([Cloud(points=np.zeros((10, 3)))], progress=False)
    y, z = np.meshgrid(np.arange(0, 4, 0.05), np.arange(0, 2, 0.05))
    wall = Cloud(points=np.stack([np.zeros(y.size), y.ravel(), z.ravel()], axis=1))
    with pytest.raises(ValueError, match="no floor"):
        prepare_map([wall], progress=False)
    with pytest.raises(ValueError, match="must be positive"):
        TlsScanner(azimuth_step_deg=0)
    with pytest.raises(FileNotFoundError):
        prepare_map(["/nonexistent/survey.e57"], progress=False)


def test_bad_map_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        LocalizationMap.load(tmp_path / "none.dmap")
    (tmp_path / "junk.dmap").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a readable dronument map"):
        LocalizationMap.load(tmp_path / "junk.dmap")


def test_cli_survey_prepare_show(tmp_path):
    runner = CliRunner()
    result = runner.invoke(
        app, ["survey", "-o", str(tmp_path / "s.ply"), "--step", "1.0", "--stations", "3"]
    )
    assert result.exit_code == 0, result.output
    result = runner.invoke(
        app, ["map", "prepare", str(tmp_path / "s.ply"), "-o", str(tmp_path / "m.dmap")]
    )
    assert result.exit_code == 0, result.output
    assert "map written" in result.output
    result = runner.invoke(
        app, ["map", "show", str(tmp_path / "m.dmap"), "-o", str(tmp_path / "m.png")]
    )
    assert result.exit_code == 0, result.output
    assert (tmp_path / "m.png").read_bytes()[:4] == b"\x89PNG"
    # A failing preparation writes nothing.
    (tmp_path / "bad.xyz").write_text("nan nan nan\n")
    result = runner.invoke(
        app, ["map", "prepare", str(tmp_path / "bad.xyz"), "-o", str(tmp_path / "bad.dmap")]
    )
    assert result.exit_code == 2
    assert not (tmp_path / "bad.dmap").exists() and not list(tmp_path.glob("*.tmp"))
