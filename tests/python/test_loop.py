# SPDX-License-Identifier: BSD-3-Clause
"""The closed loop in the church: the full localization in the feedback loop."""

import numpy as np
import pytest
from dronument.sim.dynamics import MultirotorSettings
from dronument.sim.trajectory import FlightTrajectory


def in_map(trajectory: FlightTrajectory, shift) -> FlightTrajectory:
    t = trajectory
    return FlightTrajectory(t.t_s, t.p_world - shift, t.v_world, t.a_world, t.yaw_rad)


def church_flight(lmap, hover_s: float = 2.0) -> FlightTrajectory:
    """Takeoff at (8, 0) (world) to 1.7 m, hover, 3 m along the nave, hover, landing."""
    from dronument.control.references import concatenate, landing, takeoff
    from dronument.sim.dynamics import MultirotorSettings
    from dronument.sim.trajectory import plan

    shift = np.asarray(lmap.origin_shift_m)
    floor_map = lmap.ground_z(8.0 - shift[0], 0.0 - shift[1])
    rest = MultirotorSettings().rest_height_m
    start = np.array([8.0, 0.0, 0.0]) - shift
    start[2] = floor_map + rest
    up = takeoff(start, 1.5, hover_s=hover_s)
    top = up.p_world[-1]
    leg = plan([top, top + [3.0, 0.0, 0.0]], 0.8, hover_s=[0.0, 1.0])
    down = landing(leg.p_world[-1], floor_map)
    return concatenate(up, leg, down)


def test_loop_defaults_match_the_experiments_takeoff_sigma():
    from dronument import _core
    from dronument.eval.experiments import TAKEOFF_SIGMA

    assert tuple(_core.ClosedLoopParams().takeoff_sigma) == TAKEOFF_SIGMA


def test_a_reference_through_a_wall_is_refused_before_flight(church_world, church_lmap):
    from dronument.control.loop import ClosedLoop
    from dronument.control.references import hover
    from dronument.sim.trajectory import plan

    reference = church_flight(church_lmap)
    top = reference.p_world[np.argmax(reference.p_world[:, 2])]
    # From the nave sideways through its wall and out of the map.
    lo, hi = church_lmap.octree.bounds()
    through = plan([top, [top[0], hi[1] + 2.0, top[2]]], 0.8, hover_s=0.0)
    with pytest.raises(ValueError, match="refused before flight"):
        ClosedLoop(church_world, church_lmap, through)
    with pytest.raises(ValueError, match="refused before flight"):
        ClosedLoop(church_world, church_lmap, hover([top[0], hi[1] + 2.0, top[2]], 2.0))


def test_same_seed_gives_identical_records(church_world, church_lmap):
    from dronument.control.loop import ClosedLoop

    reference = church_flight(church_lmap)
    runs = [ClosedLoop(church_world, church_lmap, reference, seed=s).run(2.0) for s in (5, 5, 6)]
    a, b, c = runs
    for name in ("p_true_map", "p_est_map", "rotor_speed_cmd_rad_s", "fused_status"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
    assert a.p_est_map.tobytes() != c.p_est_map.tobytes()


def test_step_and_callbacks(church_world, church_lmap):
    from dronument.control.loop import ClosedLoop

    loop = ClosedLoop(church_world, church_lmap, church_flight(church_lmap), seed=1)
    assert loop.step()
    times = []
    result = loop.run(0.5, callback=lambda lp: times.append(lp.t_s), callback_rate_hz=10)
    assert len(times) == 5 and times[-1] == pytest.approx(0.5)
    assert len(result) == 50 and result.collision is None
    assert result.rotor_speed_cmd_rad_s.shape == (50, 4)
    assert np.isfinite(result.rotor_speed_cmd_rad_s).all()


@pytest.mark.slow
def test_takeoff_hover_leg_landing_with_the_localization_in_the_loop(church_world, church_lmap):
    from dronument.control.loop import ClosedLoop

    reference = church_flight(church_lmap)
    result = ClosedLoop(church_world, church_lmap, reference, seed=0).run()
    assert result.collision is None
    assert result.invalid_input_count() == 0
    assert result.fused_status_names()[-1] == "local"
    # Measured (seed 0): tracking RMSE 0.015 m, max 0.042 m, heading 0.05 deg; fused RMSE
    # 0.015 m (seeds 1 and 2: tracking 0.023 and 0.028 m, max 0.08 and 0.11 m).
    assert result.tracking_rmse_m < 0.025
    assert result.tracking_max_m < 0.06
    assert result.heading_rmse_deg < 0.5
    assert result.fused_rmse_m < 0.025
    assert result.p_true_map[-1, 2] == pytest.approx(result.rest_z_map, abs=0.01)  # landed


def test_stack_effect_wind_with_gusts_is_flown_through(church_world, church_lmap):
    from dronument.control.loop import ClosedLoop
    from dronument.sim.dynamics import WindField

    wind = WindField.church_stack_effect(gust_sigma_mps=1.0, seed=2)
    still = ClosedLoop(church_world, church_lmap, church_flight(church_lmap), seed=0).run(10.0)
    gusty = ClosedLoop(church_world, church_lmap, church_flight(church_lmap), wind=wind, seed=0)
    result = gusty.run(10.0)
    assert result.collision is None
    assert result.p_true_map.tobytes() != still.p_true_map.tobytes()  # the wind is felt
    assert result.tracking_rmse_m < 0.06  # measured 0.044 m (max 0.13 m), 1 m/s gusts


def test_mpc_horizons_statuses_phases_and_touchdown_are_recorded(church_world, church_lmap):
    from dronument.control import FlightEnd, FlightPhase, QpStatus
    from dronument.control.loop import ClosedLoop

    reference = church_flight(church_lmap)
    loop = ClosedLoop(church_world, church_lmap, reference, seed=2)
    result = loop.run()  # the reference's end, then up to 4 s for the touchdown
    assert result.end == FlightEnd.TOUCHDOWN and loop.ended and not loop.step()
    assert reference.t_s[-1] - 2.0 < result.touchdown_t_s < reference.t_s[-1] + 4.0
    assert result.phase[0] == FlightPhase.GROUNDED and result.phase[-1] == FlightPhase.LANDED
    assert (result.phase == FlightPhase.FLYING).sum() > 0.8 * len(result)
    steps = loop.tracker.horizon_steps
    assert result.horizons.shape == (len(result), steps, 4)
    assert result.horizon_times_s.shape == (steps,)
    flying = result.phase == FlightPhase.FLYING
    # The first predicted sample is the reference one control period on.
    np.testing.assert_allclose(result.horizons[flying, 0, :3], result.p_ref_map[flying], atol=1e-9)
    assert np.isin(result.tracker_status, [QpStatus.SOLVED, QpStatus.SOFTENED]).all()
    assert (result.tracker_iterations[flying] >= 0).all() and result.tracker_solve_s.max() < 0.05
    # On the floor before takeoff the motors idle; the reference is smooth and within its limits.
    idle = MultirotorSettings().min_rotor_speed_rad_s
    assert np.all(result.rotor_speed_cmd_rad_s[result.phase == FlightPhase.GROUNDED] == idle)
    horizontal = loop.tracker.horizontal.speed
    assert np.abs(result.v_ref[:, :2]).max() <= horizontal + 1e-6
    assert result.summary()["end"] == "touchdown"


def test_the_log_round_trips_and_a_failed_write_leaves_nothing(church_world, church_lmap, tmp_path):
    from dronument.control.loop import ClosedLoop

    result = ClosedLoop(church_world, church_lmap, church_flight(church_lmap), seed=1).run(3.0)
    path = result.save(tmp_path / "log.npz")
    log = np.load(path)
    for name in ("p_true_map", "p_ref_map", "thrust_cmd_n", "rotor_speed_rad_s", "horizons"):
        np.testing.assert_array_equal(log[name], getattr(result, name))
    assert int(log["end"]) == result.end
    with pytest.raises(OSError):
        result.save(tmp_path / "missing" / "log.npz")
    assert not list((tmp_path / "missing").parent.glob("missing*"))


def test_the_direct_stage_hands_the_desired_trajectory_through(church_world, church_lmap):
    from dronument.control.loop import ClosedLoop, ReferenceStage

    loop = ClosedLoop(
        church_world, church_lmap, church_flight(church_lmap), seed=1, stage=ReferenceStage.DIRECT
    )
    result = loop.run(8.0)
    assert result.horizons.shape[1] == 0
    np.testing.assert_allclose(result.p_ref_map, result.p_des_map, atol=1e-12)
    assert result.tracking_rmse_m < 0.06


def test_a_tracker_for_another_control_rate_is_refused(church_world, church_lmap):
    from dataclasses import replace

    from dronument.control import TrackerSettings
    from dronument.control.loop import ClosedLoop

    with pytest.raises(ValueError, match="control_period_s"):
        ClosedLoop(
            church_world,
            church_lmap,
            church_flight(church_lmap),
            tracker=replace(TrackerSettings(), control_period_s=0.02),
        )


def test_the_supervisor_reacts_to_the_operator_and_to_faults(church_world, church_lmap):
    from dronument.control import FlightEnd
    from dronument.control.loop import ClosedLoop
    from dronument.safety import SafetyAction

    reference = church_flight(church_lmap, hover_s=6.0)
    loop = ClosedLoop(church_world, church_lmap, reference, seed=3)
    loop.run(6.0)
    assert loop.reaction == SafetyAction.NONE
    here = loop.p_est_map.copy()
    loop.command("land")
    result = loop.run(30.0)
    assert loop.reaction == SafetyAction.LAND and result.end == FlightEnd.TOUCHDOWN
    assert np.linalg.norm(result.p_true_map[-1, :2] - here[:2]) < 0.3
    assert ("land" in dict((a, t) for t, a in result.reactions())) and result.collision is None
    with pytest.raises(ValueError, match="unknown operator command"):
        loop.command("fly to the moon")

    faulty = ClosedLoop(church_world, church_lmap, reference, seed=3)
    faulty.corrupt_estimate(5.0, 5.2, nan=True)
    result = faulty.run(30.0)
    assert SafetyAction.FAILSAFE_LAND in set(result.safety_action.tolist())
    assert result.collision is None and np.isfinite(result.rotor_speed_cmd_rad_s).all()
    with pytest.raises(ValueError, match="unknown streams"):
        faulty.cut_streams(1.0, 2.0, radar=True)


def vault_flight(lmap) -> FlightTrajectory:
    """Up the nave between the arcade beams (a corridor closed by far end walls), past the
    clerestory windows, and side to side inside the barrel vault at 11.5 m, then down."""
    from dronument.control.references import concatenate, landing
    from dronument.sim.trajectory import plan

    shift = np.asarray(lmap.origin_shift_m)
    points = [
        [27.5, 0, 0.2],
        [27.5, 0, 1.2],
        [24, 0, 2.5],
        [15, 0, 6.0],
        [13, 0, 9.0],
        [15, 0.5, 11.5],
        [17, -0.5, 11.5],
        [15, 0, 11.5],
        [15, 0, 8],
        [20, 0, 4],
        [27.5, 0, 1.2],
    ]
    up = plan(np.asarray(points, float) - shift, 0.8, 1.0, hover_s=1.0)
    return concatenate(up, landing(up.p_world[-1], lmap.ground_z(*up.p_world[-1][:2])))


@pytest.mark.parametrize("seed", [0, 1])
def test_localization_holds_high_in_the_nave_and_the_vault(church_world, church_lmap, seed):
    # Regression: along the corridor the ICP left x at its guess (point-to-point steps too small
    # to count) while claiming centimetres, and the slab was kept while the scan plane tilted
    # across the curved vault: errors of 0.3-0.6 m above 6 m and ICP rejections in a row.
    from dronument.control.loop import ClosedLoop, FlightEnd
    from dronument.safety.status import SafetyAction

    result = ClosedLoop(church_world, church_lmap, vault_flight(church_lmap), seed=seed).run()
    assert result.end == FlightEnd.TOUCHDOWN and result.collision is None
    assert result.p_true_map[:, 2].max() > 11.0
    high = result.tracked & (result.p_true_map[:, 2] > 5.5)
    error = np.abs(result.p_est_map - result.p_true_map)[high]
    assert error[:, 0].max() < 0.15 and error[:, 1].max() < 0.15, error.max(axis=0)
    assert result.safety_action.max() <= SafetyAction.WARN  # no hold, no landing
