# SPDX-License-Identifier: BSD-3-Clause
"""Monte Carlo localization: global starts, kidnapping, consistency while tracking, bad input.
Worlds are never the maps: each map is prepared from a simulated TLS survey of its world."""

from __future__ import annotations

import dronument
import numpy as np
import pytest
from dronument import _core
from dronument.core.settings import to_native
from dronument.eval.experiments import global_start_trial, kidnap_trial, success_rate
from dronument.eval.reference import Reference, truth_in_map
from dronument.localization import GlobalLocalizer, LocalizerSettings, MclSettings, MclStatus
from dronument.map import OccupancyMap, prepare_map
from dronument.sim import (
    TlsScanner,
    free_space_stations,
    paper_trial,
    plan,
    simulate_flight,
    simulate_survey,
)

SCANNER = TlsScanner(azimuth_step_deg=0.4, elevation_step_deg=0.4)


@pytest.fixture(scope="module")
def church_mcl_map(church_lmap):
    return church_lmap


@pytest.fixture(scope="module")
def geb079_world_and_map(geb079_path):
    octree = OccupancyMap.load(str(geb079_path))
    world = dronument.World.from_map(octree, "geb079")
    survey = simulate_survey(
        world, free_space_stations(octree, count=20, seed=0), SCANNER, seed=1, progress=False
    )
    return world, prepare_map([survey], progress=False)


def global_success(world, lmap, seeds) -> float:
    """Share of global starts (the campaign's kind "global": a random 6 s flight, MCL from an
    unknown start, within 0.3 m and 5 degrees 5 s after the first scan) that succeed."""
    return success_rate([global_start_trial(world, lmap, seed) for seed in seeds])


@pytest.mark.slow
def test_global_localization_in_the_church_from_uniform_starts(church_world, church_mcl_map):
    # 100 independent seeds (`dronument campaign`, kind global) succeed at 92 % with the
    # ambiguity check (89 % without): the failures lock onto places the survey map explains
    # better than the true one, or onto the church's near mirror image, on these short flights.
    # On the 40 seeds 0..39 the rate must stay within 3 binomial sigmas of that
    # (0.92 - 3 * 0.043 = 0.79).
    assert global_success(church_world, church_mcl_map, range(40)) >= 0.79


@pytest.mark.slow
def test_global_localization_in_geb079_from_uniform_starts(geb079_world_and_map):
    # An exact regression record of the named seeds 0..19, not a measured rate.
    world, lmap = geb079_world_and_map
    assert global_success(world, lmap, range(20)) >= 0.9


def test_kidnapped_vehicle_is_reported_lost_and_recovers(church_world, church_mcl_map):
    first = plan(
        np.array([[8.0, 1.0, 2.5], [10.0, 1.5, 2.5]]), 0.5, hover_s=[1.0, 4.0], yaw_rad=[0.3, 0.5]
    )
    second = plan(
        np.array([[22.0, -2.0, 3.5], [20.5, -1.0, 3.5]]),
        0.5,
        hover_s=[1.0, 12.0],
        yaw_rad=[2.0, 2.2],
    )
    a = simulate_flight(church_world, first, seed=1)
    teleport_s = a.duration_s + 0.01
    b = simulate_flight(church_world, second, seed=2).delayed(teleport_s)
    loc = GlobalLocalizer(church_mcl_map, seed=0)
    loc.run(a, progress=False)
    track = loc.run(b, progress=False)
    # Truth at 100 Hz; the teleport is the one gap longer than 15 ms, where nothing is judged.
    truth = Reference(
        *[np.concatenate(parts) for parts in zip(truth_in_map(a), truth_in_map(b))], max_gap_s=0.015
    )
    valid, dp, dyaw = truth.errors(track.t_s, track.p_map, track.yaw_rad)
    err = np.where(valid, np.linalg.norm(dp, axis=1), np.inf)
    yaw_err = np.where(valid, np.abs(dyaw), np.inf)
    before = track.t_s < teleport_s
    assert (
        track.status_names()[int(np.flatnonzero(before)[-1])] == "converged"
        and err[before][-1] < 0.3
    )
    after = np.flatnonzero(~before)
    lost = [k for k in after if track.status[k] == MclStatus.LOST]
    assert lost and track.t_s[lost[0]] - teleport_s < 3.0  # lost raised soon after the teleport
    ok = [
        k
        for k in after
        if err[k] < 0.3 and yaw_err[k] < np.radians(5) and track.status[k] == MclStatus.CONVERGED
    ]
    assert ok and track.t_s[ok[0]] - teleport_s < 10.0  # and recovered to the same tolerance


def test_a_kidnapped_vehicle_is_flagged_diverged_at_once_and_recovers(church_world, church_lmap):
    # The full pipeline tracking from a known start, then carried unseen 10+ m away (seed 0;
    # bench/trust/kidnap.py measures many seeds).
    run = kidnap_trial(church_world, church_lmap, seed=0)
    assert run["carried_m"] > 5.0 and run["error_before_m"] < 0.1
    assert run["flagged_after_s"] is not None and run["flagged_after_s"] < 1.0
    assert run["wrong_claimed_s"] < 1.0  # no fix claimed while wrong beyond the first moments
    assert run["recovered_after_s"] is not None and run["recovered_after_s"] < 10.0


def test_tracking_estimate_is_consistent_with_its_covariance(church_world, church_mcl_map):
    flight = simulate_flight(church_world, paper_trial(1, church_world), seed=0)
    t, p, yaw = truth_in_map(flight, church_mcl_map.origin_shift_m)
    loc = GlobalLocalizer(church_mcl_map, seed=0)
    loc.set_initial_pose(p[0], yaw[0], (0.1, 0.1, 0.05, 0.03))
    track = loc.run(flight, progress=False)
    i = np.clip(np.searchsorted(t, track.t_s), 0, len(t) - 1)
    airborne = p[i, 2] > 0.5
    d = (track.p_map - p[i])[airborne]
    dyaw = ((track.yaw_rad - yaw[i] + np.pi) % (2 * np.pi) - np.pi)[airborne]
    cov = track.covariance[airborne]
    m2_xy = np.einsum("ni,nij,nj->n", d[:, :2], np.linalg.inv(cov[:, :2, :2]), d[:, :2])
    assert np.mean(m2_xy <= 9.0) >= 0.95  # inside the 3-sigma ellipse
    assert np.mean(np.abs(d[:, 2]) <= 3 * np.sqrt(cov[:, 2, 2])) >= 0.95
    assert np.mean(np.abs(dyaw) <= 3 * np.sqrt(cov[:, 3, 3])) >= 0.95
    assert np.sqrt(np.mean(np.sum(d**2, axis=1))) < 0.1 and np.all(
        track.status[airborne] == MclStatus.CONVERGED
    )


def test_kld_bound_follows_fox():
    for k in (2, 10, 100, 1000):
        a = 2.0 / (9.0 * (k - 1))
        expected = (k - 1) / (2 * 0.05) * (1 - a + np.sqrt(a) * 2.326) ** 3
        assert abs(_core.kld_bound(k, 0.05, 2.326) - np.ceil(expected)) <= 1
    assert _core.kld_bound(1, 0.05, 2.326) == 1


def test_bad_input_is_refused_or_skipped(church_world, church_mcl_map):
    loc = GlobalLocalizer(church_mcl_map, seed=0)
    loc.add_imu(0.0, [0, 0, 0], [0, 0, 9.81])
    loc.add_imu(0.01, [0, 0, 0], [0, 0, 9.81])
    with pytest.raises(ValueError, match="backwards"):
        loc.add_imu(0.005, [0, 0, 0], [0, 0, 9.81])
    with pytest.raises(ValueError, match="finite"):
        loc.add_imu(0.02, [np.nan, 0, 0], [0, 0, 9.81])
    # A scan without any valid return is skipped: no update, no NaN estimate.
    assert loc.add_scan(0.0, np.full(800, np.nan), -np.pi, 2 * np.pi / 800, 0.0) == 0
    assert len(loc.track()) == 0
    with pytest.raises(ValueError, match="no beams"):
        loc.add_scan(0.05, [], -np.pi, 0.01, 0.0)
    with pytest.raises(ValueError, match="negative"):
        loc.add_scan(0.05, [-1.0] * 10, -np.pi, 0.01, 0.0)
    with pytest.raises(ValueError, match=r"unknown setting.*particles.*localizer"):
        GlobalLocalizer(church_mcl_map, {"particles": 3})
    with pytest.raises(ValueError, match=r"unknown value 'magic'.*mcl\.model"):
        GlobalLocalizer(church_mcl_map, LocalizerSettings.from_dict({"mcl": {"model": "magic"}}))
    with pytest.raises(ValueError, match="no free space"):
        GlobalLocalizer(church_world.voxelize(0.2))  # occupied voxels only: nowhere to fly
    mcl = _core.MonteCarloLocalizer(
        church_mcl_map.octree._map, to_native(MclSettings(), _core.MclParams()), 0
    )
    mcl.init_pose(np.array([10.0, 0.0, 2.0]), 0.0, np.array([0.1, 0.1, 0.1, 0.1]), 100)
    with pytest.raises(ValueError, match="NaN"):
        mcl.update(
            np.zeros((1, 3)), np.array([[1.0, 0, 0]]), np.array([np.nan]), np.ones(1), np.nan
        )


def test_icp_target_is_the_visible_slab_and_agrees_with_octree_rays(church_mcl_map):
    from dronument.localization import TargetSettings, icp_target

    settings = TargetSettings(point_radius_m=0.1)
    for p in ([14.0, 1.0, 2.5], [6.0, -6.5, 2.0], [28.0, 0.0, 5.0]):
        R = np.eye(3)
        slab = icp_target(church_mcl_map, p, R, settings, method="slab", return_index=True)
        d = church_mcl_map.points_m[slab] - p
        assert (
            len(slab) > 3000
            and np.all(np.abs(d[:, 2]) <= 0.3 + 1e-9)
            and np.all(np.linalg.norm(d, axis=1) <= 25.0)
        )
        fast = set(icp_target(church_mcl_map, p, R, settings, return_index=True).tolist())
        ref = set(
            icp_target(church_mcl_map, p, R, settings, method="octomap", return_index=True).tolist()
        )
        assert fast <= set(slab.tolist()) and 0.4 * len(slab) < len(fast) < len(
            slab
        )  # some points are hidden
        assert 1.0 - len(fast ^ ref) / len(slab) >= 0.9
    # A tilted scan plane takes points off the horizontal slab.
    tilted = icp_target(
        church_mcl_map, [14.0, 1.0, 2.5], dronument_rotation_x(0.2), settings, method="slab"
    )
    assert np.abs(tilted[:, 2] - 2.5).max() > 0.5
    with pytest.raises(ValueError, match="finite"):
        icp_target(church_mcl_map, [np.nan, 0, 0], np.eye(3))
    with pytest.raises(ValueError, match="unknown target method"):
        icp_target(church_mcl_map, [14.0, 1.0, 2.5], np.eye(3), method="magic")


def dronument_rotation_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def test_a_half_turn_symmetric_room_is_reported_ambiguous_with_both_poses():
    # The 10 x 6 m box room maps onto itself under a half turn about its centre: a hovering
    # vehicle cannot tell its pose from the twin's. The check must say "ambiguous" and name
    # both; without it the MCL claims one of them.
    from conftest import box_room_primitives

    room = dronument.World(box_room_primitives("wall"), "room")
    stations = [[2.5, 3.0, 1.5], [7.5, 3.0, 1.5]]  # symmetric too
    lmap = prepare_map(
        [simulate_survey(room, stations, SCANNER, seed=0, progress=False)], progress=False
    )
    truth_p, truth_yaw = np.array([3.2, 2.1, 1.4]), 0.5
    flight = simulate_flight(
        room,
        plan(
            [truth_p, truth_p + [0.01, 0.0, 0.0]],
            0.2,
            hover_s=[4.0, 4.0],
            yaw_rad=[truth_yaw, truth_yaw],
        ),
        seed=3,
    )
    checked = GlobalLocalizer(lmap, LocalizerSettings(global_particles=20000), seed=0)
    track = checked.run(flight, progress=False)
    assert not (track.status == MclStatus.CONVERGED).any()
    ambiguous = np.flatnonzero(track.status == MclStatus.AMBIGUOUS)
    assert len(ambiguous) > 0
    shift = lmap.origin_shift_m
    twin_p = np.array([10.0, 6.0]) - truth_p[:2]
    rows = checked.hypotheses(int(ambiguous[-1]))
    assert rows.shape[1] == 5 and len(rows) >= 2
    xy = rows[:, :2] + np.asarray(shift)[:2]
    assert np.min(np.linalg.norm(xy - truth_p[:2], axis=1)) < 0.3
    assert np.min(np.linalg.norm(xy - twin_p, axis=1)) < 0.3
    with pytest.raises(ValueError, match="index"):
        checked.hypotheses(len(track))
    unchecked = GlobalLocalizer(
        lmap, LocalizerSettings(global_particles=20000, check_ambiguity=False), seed=0
    ).run(flight, progress=False)
    assert unchecked.status[-1] == MclStatus.CONVERGED
