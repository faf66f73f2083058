# SPDX-License-Identifier: BSD-3-Clause
"""Flights: the paper's trials, replayed real trajectories, sensor streams, world effects, logs."""

from __future__ import annotations

import dronument
import numpy as np
import pytest
from conftest import box_room_primitives
from dronument.cli import app
from dronument.io import read_flight, write_flight
from dronument.sim import (
    PAPER_TRIALS,
    FlightTrajectory,
    LidarSettings,
    Primitive,
    RangefinderSettings,
    SensorConfig,
    WorldEffects,
    collisions,
    paper_trial,
    plan,
    replay_tum,
    simulate_flight,
)
from typer.testing import CliRunner

SUBT = "uav_trajectories/subt_finals/uav21_3/trajectory_groundtruth.txt"


@pytest.fixture(scope="module")
def trial3_flight(church_world):
    return simulate_flight(church_world, paper_trial(3, church_world), seed=4, name="trial3")


@pytest.mark.parametrize("number", [1, 2, 3])
def test_paper_trials_match_the_table(church_world, number):
    length, average, peak = PAPER_TRIALS[number]
    trial = paper_trial(number, church_world)
    assert trial.length_m == pytest.approx(length, rel=0.05)
    assert trial.average_speed_mps == pytest.approx(average, rel=0.05)
    assert trial.speed_mps.max() == pytest.approx(peak, rel=0.05)
    assert trial.p_world[0, 2] < 0.3 and trial.p_world[:, 2].max() > 2.0  # takes off from the floor
    assert len(collisions(church_world, trial)) == 0
    assert np.abs(trial.a_world).max() <= 1.5 + 1e-9


def test_replayed_real_flight_fits_the_church(church_world, shared_data):
    trajectory = replay_tum(shared_data / SUBT, church_world)
    assert trajectory.duration_s > 30 and trajectory.length_m > 5
    assert len(collisions(church_world, trajectory)) == 0
    lo, hi = trajectory.p_world.min(axis=0), trajectory.p_world.max(axis=0)
    assert (lo >= [3.0 - 0.01, -3.01, 1.49]).all() and (hi <= [27.01, 3.01, 4.01]).all()


def test_streams_have_the_configured_rates_and_shapes(trial3_flight):
    f = trial3_flight
    duration = f.duration_s
    assert f.scan_range_m.shape == (len(f.scan_stamp_s), 800)
    assert len(f.scan_stamp_s) == pytest.approx(20 * duration, abs=2)
    assert len(f.range_down_stamp_s) == pytest.approx(100 * duration, abs=2)
    assert len(f.imu) == 3 and len(f.imu[0]["stamp_s"]) == pytest.approx(100 * duration, abs=2)
    assert f.depth_m.shape[1] == 64 * 48
    assert f.scan_time_increment_s == pytest.approx(1 / 16000)
    # Hovering at 2.3 m over the floor of the central aisle: down range about 2.22 m.
    hover = (f.range_down_stamp_s > 12.0) & (f.range_down_stamp_s < 12.5)
    assert np.nanmedian(f.range_down_m[hover]) == pytest.approx(2.3 - 0.08, abs=0.05)
    # The ceiling above the nave (vault crown at 15 m) is within the up rangefinder's 40 m.
    assert np.isfinite(f.range_up_m).mean() > 0.95
    # IMUs differ (own noise and misalignment) but all read gravity at hover.
    assert not np.array_equal(f.imu[0]["accel_mps2"], f.imu[1]["accel_mps2"])
    assert np.median(f.imu[0]["accel_mps2"][:, 2]) == pytest.approx(9.81, abs=0.2)


def test_log_round_trips_exactly(trial3_flight, tmp_path):
    back = read_flight(
        write_flight(trial3_flight, tmp_path / "trial3"), require=("scan", "imu", "truth")
    )
    for name in (
        "scan_stamp_s",
        "range_down_m",
        "range_up_m",
        "depth_m",
        "truth_p_world",
        "truth_q_world_body",
        "truth_omega_body",
    ):
        np.testing.assert_array_equal(
            getattr(back, name), getattr(trial3_flight, name), err_msg=name
        )
    np.testing.assert_array_equal(back.scan_range_m, trial3_flight.scan_range_m)
    np.testing.assert_allclose(
        back.truth_v_world, trial3_flight.truth_v_world, atol=1e-12
    )  # rotated via body frame
    for a, b in zip(back.imu, trial3_flight.imu):
        np.testing.assert_array_equal(a["gyro_rps"], b["gyro_rps"])
        np.testing.assert_array_equal(a["accel_mps2"], b["accel_mps2"])
    assert back.meta["name"] == "trial3" and back.meta["seed"] == 4


def test_same_seed_same_bytes(church_world, tmp_path):
    short = paper_trial(3, church_world)
    keep = short.t_s < 6.0
    short = FlightTrajectory(
        *(getattr(short, k)[keep] for k in ("t_s", "p_world", "v_world", "a_world", "yaw_rad"))
    )
    for i in range(2):
        (tmp_path / str(i)).mkdir()
    paths = [
        write_flight(simulate_flight(church_world, short, seed=9), tmp_path / str(i) / "run")
        for i in range(2)
    ]
    mcaps = [sorted(p.glob("*.mcap"))[0].read_bytes() for p in paths]
    assert mcaps[0] == mcaps[1]
    other = simulate_flight(church_world, short, seed=10)
    assert not np.array_equal(
        other.scan_range_m, read_flight(paths[0]).scan_range_m, equal_nan=True
    )


def _room_with_rope() -> dronument.World:
    prims = box_room_primitives("wall")
    prims.append(
        Primitive.cylinder([5.0, 3.0, 0.0], 2, 0.01, 0.0, 4.0, "rope").made_of(
            dronument.sim.world.Material.THIN
        )
    )
    return dronument.World(prims, "room with a rope")


def _hover(p, seconds=1.0) -> FlightTrajectory:
    return plan([p, p], hover_s=seconds / 2)


def test_ropes_glass_people_dust_and_moved_furniture(church_world):
    room = _room_with_rope()
    quiet = SensorConfig(
        lidar=LidarSettings(noise_fraction=0.0, dropout_probability=0.0),
        range_down=RangefinderSettings(noise_m=0.0),
        range_up=RangefinderSettings(noise_m=0.0, up=True, mount=SensorConfig().range_up.mount),
    )
    f = simulate_flight(
        room, _hover([4.15, 2.995, 2.0]), quiet
    )  # the rope off the pixel grid centre
    forward = quiet.lidar.beams // 2
    assert np.nanmedian(f.scan_range_m[:, forward]) == pytest.approx(
        5.85, abs=0.01
    )  # the rope is missed
    h, w = f.depth_shape
    middle_row = f.depth_m[:, (h // 2) * w : (h // 2 + 1) * w]
    assert np.nanmin(middle_row) == pytest.approx(
        0.7, abs=0.05
    )  # the depth camera sees it 0.7 m ahead
    # A person standing under the vehicle.
    person = WorldEffects(walkers=((3.0, 3.0, 0.0, 3.0, 3.0, 0.0, 0.0, 0.25, 1.75),))
    g = simulate_flight(room, _hover([3.0, 3.0, 3.0]), quiet, person)
    assert np.nanmedian(g.range_down_m) == pytest.approx(3.0 - 0.08 - 1.75, abs=0.02)
    # Dust: early returns.
    dusty = simulate_flight(
        room, _hover([4.15, 3.0, 2.0]), quiet, WorldEffects(dust_probability=0.05)
    )
    assert np.mean(dusty.scan_range_m < f.scan_range_m - 0.05) == pytest.approx(0.05, abs=0.01)
    # Glass panes in the church windows give no return: a beam out of a south window.
    window = simulate_flight(church_world, _hover([12.5, -7.0, 3.5]), quiet)
    south = int(round((-np.pi / 2 - window.scan_angle_min_rad) / window.scan_angle_increment_rad))
    assert np.isinf(window.scan_range_m[:, south]).all()
    # Furniture moved since the survey: the pews are elsewhere for the flight.
    moved = WorldEffects(moved_labels=("pew",), moved_offset_m=(0.0, 0.0, -0.5)).apply(church_world)
    seat = next(p for p in church_world.primitives if p.label == "pew")
    centre_xy = 0.5 * (np.asarray(seat.bounds()[0]) + np.asarray(seat.bounds()[1]))
    assert church_world.contains([centre_xy])[0] and not moved.contains([centre_xy])[0]


def test_bad_input(church_world, tmp_path):
    with pytest.raises(ValueError, match=r"lidar\.rate_hz"):
        SensorConfig(lidar=LidarSettings(rate_hz=-20.0))
    with pytest.raises(ValueError, match=r"range_down\.noise_m"):
        SensorConfig(range_down=RangefinderSettings(noise_m=-0.01))
    with pytest.raises(ValueError, match=r"unknown setting.*'sensors\.lidar'"):
        SensorConfig.from_dict({"lidar": {"beam_count": 3}})
    with pytest.raises(ValueError, match="strictly increasing"):
        FlightTrajectory(
            np.array([0.0, 1.0, 0.5]),
            np.zeros((3, 3)),
            np.zeros((3, 3)),
            np.zeros((3, 3)),
            np.zeros(3),
        )
    through_wall = plan([[15.0, 0.0, 2.0], [15.0, -12.0, 2.0]], hover_s=0.0)
    with pytest.raises(ValueError, match="passes through a solid"):
        dronument.sim.trajectory._check_free(church_world, through_wall, "flight")
    with pytest.raises(ValueError, match="trial must be"):
        paper_trial(4)
    (tmp_path / "bad.txt").write_text("1 2 3\n")
    with pytest.raises(ValueError, match="TUM"):
        replay_tum(tmp_path / "bad.txt")
    with pytest.raises(FileNotFoundError):
        read_flight(tmp_path / "none")
    with pytest.raises(ValueError, match=r"unknown setting\(s\) \['sonar'\] in 'sensors'"):
        SensorConfig.from_dict({"lidar": {"rate_hz": 10.0}, "sonar": {"rate_hz": 5.0}})
    assert SensorConfig.from_dict({"lidar": {"beams": 400}}).lidar.beams == 400
    with pytest.raises(ValueError, match="unknown stream"):
        read_flight(tmp_path, require=("gps",))


def test_bags_from_elsewhere(shared_data, trial3_flight, tmp_path):
    ros1 = read_flight(
        shared_data / "evo" / "ROS_example.bag", require=("truth",), topics={"truth": "groundtruth"}
    )
    assert len(ros1.truth_stamp_s) == 12765 and np.isfinite(ros1.truth_p_world).all()
    with pytest.raises(ValueError, match="lacks the stream"):
        read_flight(shared_data / "evo" / "ROS_example.bag")  # no /scan in it


def test_cli_simulate(tmp_path):
    result = CliRunner().invoke(
        app, ["simulate", "-o", str(tmp_path / "t3"), "--trial", "3", "--people", "1"]
    )
    assert result.exit_code == 0, result.output
    flight = read_flight(
        tmp_path / "t3", require=("scan", "imu", "range_down", "range_up", "truth")
    )
    assert flight.duration_s == pytest.approx(41.5, abs=0.5)
    result = CliRunner().invoke(app, ["simulate", "-o", str(tmp_path / "t3")])
    assert result.exit_code == 2 and "exists" in result.output
