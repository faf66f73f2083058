# SPDX-License-Identifier: BSD-3-Clause
"""The full localization pipeline (MCL, scan-bundle ICP, vertical estimate, Kalman filter) on the
paper's three trials in the church. The map is prepared from a simulated TLS survey of the world
the flights are simulated in: world != map."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from dronument import _core
from dronument.eval.experiments import TAKEOFF_SIGMA
from dronument.eval.paper_table import PAPER_TABLE
from dronument.eval.reference import Reference
from dronument.localization import FusedStatus, IcpStatus, Localizer, LocalStatus, PipelineSettings
from dronument.sim import WorldEffects, paper_trial, simulate_flight


@pytest.fixture(scope="module")
def church_map(church_lmap):
    return church_lmap


def localize(lmap, flight, settings=None, seed=0):
    ref = Reference.from_flight(flight, lmap.origin_shift_m)
    loc = Localizer(lmap, settings, seed=seed)
    loc.set_initial_pose(ref.p_map[0], ref.yaw_rad[0], TAKEOFF_SIGMA)
    return loc, loc.run(flight, progress=False), ref


@pytest.fixture(scope="module")
def trials(paper_runs):
    return {n: (r.flight, r.result, r.reference) for n, r in paper_runs.items()}


@pytest.mark.parametrize("n", [1, 2, 3])
def test_fused_accuracy_on_the_paper_trials(paper_runs, n):
    run = paper_runs[n]
    res, ref = run.result, run.reference
    f = res.fused
    assert np.isfinite(f.p_map).all() and np.isfinite(f.covariance).all()
    assert (
        f.t_s[0] - ref.t_s[0] < 1.0 and ref.t_s[-1] - f.t_s[-1] < 0.1
    )  # the whole flight, takeoff included
    fused = run.metrics.stages["fused"]  # the numbers the demo's report and metrics.json quote
    assert fused.samples > 0.95 * run.flight.duration_s * 100
    assert fused.rmse_translation_m <= 0.05 and fused.rmse_yaw_deg <= 0.75
    assert fused.max_translation_error_m <= 0.20 and fused.max_yaw_error_deg <= 3.0
    # Cross-check the table's numbers against errors computed directly.
    valid, dp, dyaw = ref.errors(f.t_s, f.p_map, f.yaw_rad)
    live = valid & (f.status != FusedStatus.UNINITIALIZED)
    err, dyaw = np.linalg.norm(dp[live], axis=1), dyaw[live]
    assert fused.rmse_translation_m == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-6)
    assert fused.max_yaw_error_deg == pytest.approx(np.degrees(np.abs(dyaw).max()), rel=1e-6)
    # The trial matches the paper's length and speeds (5 %).
    paper = PAPER_TABLE[f"trial{n}"]
    for key in ("length_m", "avg_velocity_mps", "max_velocity_mps"):
        assert getattr(run.metrics, key) == pytest.approx(paper[key], rel=0.05), key
    # The local refinement holds most of the flight and beats MCL alone laterally.
    assert np.mean(res.local.status == LocalStatus.OK) > 0.8
    stages = run.metrics.stages
    assert stages["local"].rmse_lateral_m < stages["global"].rmse_lateral_m
    assert fused.rmse_lateral_m < stages["global"].rmse_lateral_m


def test_icp_covariance_is_consistent(trials):
    # Normalized estimation error squared of the accepted ICP results over the three trials (3 DoF).
    nees = []
    for flight, res, ref in trials.values():
        loc = res.local
        ok = loc.status == LocalStatus.OK
        valid, dp, dyaw = ref.errors(loc.t_s[ok], loc.pose[ok, :2], loc.pose[ok, 2])
        e = np.c_[dp, dyaw][valid]
        nees.append(np.einsum("ni,nij,nj->n", e, np.linalg.inv(loc.covariance[ok][valid]), e))
    nees = np.concatenate(nees)
    assert len(nees) > 1000
    assert 1.0 <= nees.mean() <= 6.0
    assert np.mean(nees <= 14.16) >= 0.95  # 14.16: the 99.7 % quantile of chi-square with 3 DoF


def test_people_below_and_no_ceiling_keep_z(church_world, church_map):
    traj = paper_trial(1, church_world)
    t, p = traj.t_s - traj.t_s[0], traj.p_world
    a, b = p[np.searchsorted(t, 20.0)], p[np.searchsorted(t, 35.0)]
    walkers = (
        (a[0], a[1], 0.0, b[0], b[1], 0.0, 0.6, 0.3, 1.8),
        (b[0], b[1], 0.0, a[0], a[1], 0.0, 0.4, 0.3, 1.7),
    )
    flight = simulate_flight(church_world, traj, effects=WorldEffects(walkers=walkers), seed=4)
    no_ceiling = (flight.range_up_stamp_s > 40.0) & (flight.range_up_stamp_s < 50.0)
    flight = replace(flight, range_up_m=np.where(no_ceiling, np.inf, flight.range_up_m))
    _, res, ref = localize(church_map, flight)
    f = res.fused
    valid, dp, _ = ref.errors(f.t_s, f.p_map, f.yaw_rad)
    assert np.abs(dp[valid, 2]).max() < 0.1
    assert res.vertical.obstacle_below.any()  # the people were seen, and not taken for the floor


def test_bad_input_reports_invalid_and_carries_on(church_world, church_map):
    flight = simulate_flight(church_world, paper_trial(3, church_world), seed=5)
    ranges = flight.scan_range_m.copy()
    ranges[100:130, 10:] = np.inf  # scans with too few points
    ranges[200:205] = np.nan  # invalid beams
    down = flight.range_down_m.copy()
    down[1500:2500] = down[1500]  # a stuck rangefinder
    keep = [(d["stamp_s"] < 25.0) | (d["stamp_s"] > 25.5) for d in flight.imu]  # an IMU gap
    imu = [
        {k: (v[m] if isinstance(v, np.ndarray) and len(v) == len(m) else v) for k, v in d.items()}
        for d, m in zip(flight.imu, keep)
    ]
    bad = replace(flight, scan_range_m=ranges, range_down_m=down, imu=imu)
    _, res, ref = localize(church_map, bad)
    f = res.fused
    assert (
        np.isfinite(f.p_map).all()
        and np.isfinite(f.yaw_rad).all()
        and np.isfinite(f.covariance).all()
    )
    assert res.vertical.down_stuck.any()
    few = (res.local.t_s > flight.scan_stamp_s[100]) & (res.local.t_s < flight.scan_stamp_s[129])
    assert (res.local.status[few] != LocalStatus.OK).any()
    valid, dp, _ = ref.errors(f.t_s, f.p_map, f.yaw_rad)
    assert np.linalg.norm(dp[valid], axis=1).max() < 0.5


def test_fast_icp_matches_pcl_on_a_bundle(church_world, church_map):
    flight = simulate_flight(church_world, paper_trial(2, church_world), seed=6)
    cut = flight.duration_s * 0.5
    part = replace(
        flight,
        scan_range_m=flight.scan_range_m[flight.scan_stamp_s < cut],
        scan_stamp_s=flight.scan_stamp_s[flight.scan_stamp_s < cut],
    )
    loc, res, reference = localize(church_map, part)
    tt, pt, yt = reference.t_s, reference.p_map, reference.yaw_rad
    ref, w = loc.last_reference()
    target = loc.target_points()
    t_ref = res.local.t_s[-1]
    truth_p, truth_yaw = np.interp(t_ref, tt, pt[:, 0]), np.interp(t_ref, tt, pt[:, 1])
    truth = np.array([truth_p, truth_yaw, np.interp(t_ref, tt, np.unwrap(yt))])
    guess = truth + [0.04, -0.03, 0.01]
    fast = _core.icp2d(ref, _core.IcpTarget(target, 0.05, 0.15, 0.3), guess, _core.IcpParams(), w)
    pcl = _core.icp2d_pcl(ref, target, guess, _core.IcpParams())
    e_fast = np.hypot(*(fast["pose"][:2] - truth[:2]))
    e_pcl = np.hypot(*(pcl["pose"][:2] - truth[:2]))
    assert fast["status"] in (IcpStatus.OK, IcpStatus.NOT_CONVERGED) and e_fast < 0.03
    assert e_fast <= e_pcl + 0.005
    assert abs(fast["pose"][2] - truth[2]) < np.radians(0.3)


def test_pipeline_settings_are_checked(church_map):
    with pytest.raises(ValueError, match="unknown setting"):
        PipelineSettings.from_dict({"icp": {"iterations": 3}})
    with pytest.raises(ValueError, match="ICP settings"):
        Localizer(church_map, PipelineSettings.from_dict({"icp": {"max_iterations": 0}})).run(
            simulate_flight(_church(), paper_trial(3, _church()), seed=1), progress=False
        )
    with pytest.raises(ValueError, match="LocalizationMap"):
        Localizer(church_map.octree)


def _church():
    from dronument.sim import church

    return church()


def test_a_flight_fed_in_pieces_and_drained_gives_the_estimates_of_one_run(
    church_world, church_map
):
    """Live sensors polled every 2 s of trial 3 feed two localizers; one hands over its
    estimates after every piece. Joined, the drained pieces are the other's estimates, byte for
    byte, and the drained localizer holds nothing between pieces."""
    from dronument.localization import PipelineResult
    from dronument.sim import LiveSensors

    trajectory = paper_trial(3, church_world)
    t0 = float(trajectory.t_s[0])
    t1 = t0 + 20.0
    shift = np.asarray(church_map.origin_shift_m)
    whole, drained = Localizer(church_map, seed=2), Localizer(church_map, seed=2)
    for loc in (whole, drained):
        loc.set_initial_pose(trajectory.p_world[0] - shift, trajectory.yaw_rad[0], TAKEOFF_SIGMA)
    live = LiveSensors(church_world, seed=4, t0_s=t0)
    pieces = []
    for t in np.arange(t0 + 2.0, t1 + 1e-9, 2.0):
        messages = live.poll(trajectory, float(t))
        whole.feed(messages)
        drained.feed(messages)
        pieces.append(drained.drain())
        assert len(drained.result().fused) == 0 and len(drained.result().local) == 0
    joined, once = PipelineResult.concatenate(pieces), whole.result()
    assert len(once.fused) > 1500 and len(once.local) > 80 and len(once.global_track) > 10
    assert (once.local.status == LocalStatus.OK).mean() > 0.8  # the pieces were localized
    for stage in ("global_track", "local", "vertical", "fused"):
        a, b = getattr(joined, stage), getattr(once, stage)
        for name in vars(b):
            if name == "extra":
                continue
            x, y = getattr(a, name), getattr(b, name)
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), (
                stage,
                name,
            )
    with pytest.raises(ValueError, match="no results"):
        PipelineResult.concatenate([])


def test_an_endurance_run_localizes_every_piece_and_reports_each_window(church_world, church_map):
    from dronument.eval.endurance import endurance_run, lap_flight

    run = endurance_run(
        church_world, church_map, duration_s=60.0, piece_s=10.0, window_s=30.0, progress=False
    )
    assert [w.t_end_s for w in run.windows] == [30.0, 60.0]
    for w in run.windows:
        assert w.fused_rmse_m < 0.05 and w.fused_max_m < 0.2  # laps held the whole minute
        assert w.local_share > 0.8 and w.localize_s > 0 and w.rss_mb > 0
    s = run.summary()
    assert s["drained"] and s["fused_max_m"] == max(w.fused_max_m for w in run.windows)
    kept = endurance_run(
        church_world, church_map, duration_s=20.0, window_s=20.0, drain=False, progress=False
    )
    assert np.isnan(kept.summary()["fused_max_m"])  # its estimates stay in the localizer
    with pytest.raises(ValueError, match="shorter than"):
        endurance_run(
            church_world,
            church_map,
            duration_s=60.0,
            trajectory=lap_flight(church_map, 20.0),
            progress=False,
        )
    with pytest.raises(ValueError, match="window_s"):
        endurance_run(church_world, church_map, duration_s=60.0, window_s=5.0, progress=False)


def test_feed_refuses_what_is_not_messages_and_pieces_out_of_order(church_map, church_world):
    from dronument.sim import LiveSensors

    trajectory = paper_trial(3, church_world)
    t0 = float(trajectory.t_s[0])
    loc = Localizer(church_map, seed=2)
    shift = np.asarray(church_map.origin_shift_m)
    loc.set_initial_pose(trajectory.p_world[0] - shift, trajectory.yaw_rad[0], TAKEOFF_SIGMA)
    with pytest.raises(TypeError, match="Flight"):
        loc.feed({"scan_stamp_s": []})
    live = LiveSensors(church_world, seed=4, t0_s=t0)
    first = live.poll(trajectory, t0 + 2.0)
    second = live.poll(trajectory, t0 + 4.0)
    loc.feed(second)
    with pytest.raises(ValueError, match="backwards"):
        loc.feed(first)  # an earlier piece after a later one


def test_message_arguments_are_checked_by_name(church_map):
    loc = Localizer(church_map, seed=0)
    with pytest.raises(ValueError, match="gyro_rps must have shape"):
        loc.add_imu(0.0, [0.0, 0.0], [0.0, 0.0, 9.81])
    with pytest.raises(ValueError, match="accel_mps2 must be numbers"):
        loc.add_imu(0.0, [0.0, 0.0, 0.0], ["a", "b", "c"])
    with pytest.raises(ValueError, match="t_s must be a number"):
        loc.add_range("now", False, 1.0)
    with pytest.raises(ValueError, match="range_m must be one number per beam"):
        loc.add_scan(0.0, np.ones((4, 3)), -1.0, 0.1, 1e-4)
    with pytest.raises(ValueError, match="particles must be a whole number"):
        loc.set_initial_pose([0.0, 0.0, 1.0], 0.0, particles=float("inf"))
    with pytest.raises(ValueError, match="kMaxParticles"):
        loc.set_initial_pose([0.0, 0.0, 1.0], 0.0, particles=10**9)
    with pytest.raises(ValueError, match="kMaxParticles"):
        Localizer(church_map, global_settings={"global_particles": 10**9})
    with pytest.raises(ValueError, match="global_particles' cannot be"):
        Localizer(church_map, global_settings={"global_particles": 2**64})
