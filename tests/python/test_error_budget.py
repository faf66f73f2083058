# SPDX-License-Identifier: BSD-3-Clause
"""The error budget's sources: each changes what it names and nothing else, bad sizes are
refused, and a miscalibrated lidar shows in the fused error."""

from __future__ import annotations

import numpy as np
import pytest
from dronument.eval.error_budget import ErrorSources, budget_table_markdown, run_case
from dronument.io.cloud import Cloud
from dronument.sim.flight import SensorConfig


@pytest.mark.parametrize(
    "bad",
    [
        {"lidar_time_jitter_s": -0.001},
        {"station_error_m": -0.01},
        {"vibration": 0.5},
        {"lidar_yaw_deg": float("nan")},
        {"moved_m": "far"},
    ],
)
def test_bad_sizes_are_refused_by_name(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        ErrorSources(**bad)


def test_sensors_move_the_lidar_and_scale_the_imu_noise_only():
    base = SensorConfig()
    s = ErrorSources(lidar_yaw_deg=2.0, lidar_tilt_deg=1.0, lidar_offset_m=0.05, vibration=10.0)
    built = s.sensors(base)
    assert built.lidar.mount.p_body_m == pytest.approx((0.05, 0.0, 0.12))
    assert built.lidar.mount.rpy_rad == pytest.approx((np.radians(1.0), 0.0, np.radians(2.0)))
    assert built.imu.accel_noise_density == pytest.approx(10 * base.imu.accel_noise_density)
    assert built.imu.accel_bias_walk == base.imu.accel_bias_walk
    assert built.range_down == base.range_down and ErrorSources().sensors(base) == base


def test_stamps_are_late_and_jittered_but_keep_their_order(church_world):
    from dronument.sim import plan, simulate_flight

    flight = simulate_flight(
        church_world, plan(np.array([[8.0, 1.0, 2.0], [9.0, 1.0, 2.0]]), 0.5), seed=0
    )
    late = ErrorSources(lidar_time_offset_s=0.02).stamps(flight)
    assert np.allclose(late.scan_stamp_s - flight.scan_stamp_s, 0.02)
    assert np.array_equal(late.imu[0]["stamp_s"], flight.imu[0]["stamp_s"])
    jittered = ErrorSources(lidar_time_jitter_s=0.005).stamps(flight, seed=1)
    dt = jittered.scan_stamp_s - flight.scan_stamp_s
    assert 0.003 < dt.std() < 0.007 and np.all(np.diff(jittered.scan_stamp_s) > 0)
    assert np.array_equal(
        jittered.scan_stamp_s,
        ErrorSources(lidar_time_jitter_s=0.005).stamps(flight, seed=1).scan_stamp_s,
    )
    with pytest.raises(ValueError, match="scan period"):
        ErrorSources(lidar_time_jitter_s=0.02).stamps(flight)


def test_registration_error_moves_each_station_rigidly():
    rng = np.random.default_rng(0)
    points = rng.uniform(-5, 5, (400, 3))
    station = np.repeat(np.arange(2, dtype=np.int32), 200)
    cloud = Cloud(
        points=points,
        station=station,
        station_origins_m=np.array([[0.0, 0.0, 1.6], [4.0, 0.0, 1.6]]),
    )
    moved = ErrorSources(station_error_m=0.05, station_error_deg=0.5).survey(cloud, seed=3)
    for s in (0, 1):
        a, b = cloud.points[station == s], moved.points[station == s]
        assert not np.allclose(a, b)
        d = lambda p: np.linalg.norm(p[:, None] - p[None], axis=2)  # noqa: E731
        assert np.allclose(d(a), d(b))  # rigid within the station
    assert not np.allclose(moved.station_origins_m, cloud.station_origins_m)
    with pytest.raises(ValueError, match="station"):
        ErrorSources(station_error_m=0.05).survey(Cloud(points=points))


def test_a_lidar_mounted_off_where_the_localizer_assumes_shows_in_the_fused_error(
    church_world, church_lmap
):
    plain = run_case(church_world, church_lmap, ErrorSources(), trials=(1,))
    offset = run_case(church_world, church_lmap, ErrorSources(lidar_offset_m=0.05), trials=(1,))
    assert plain["rmse_translation_m"] < 0.03
    assert 0.03 < offset["rmse_translation_m"] < 0.08  # the 5 cm the localizer does not know
    table = budget_table_markdown(
        [{"source": "none", "label": "plain simulation", "size": None, "unit": "", **plain}]
    )
    assert f"{plain['rmse_translation_m']:.3f}" in table and "paper's real flights" in table


def test_the_command_refuses_trials_that_do_not_exist(tmp_path):
    from dronument.cli import app
    from typer.testing import CliRunner

    result = CliRunner().invoke(app, ["error-budget", "-o", str(tmp_path), "--trials", "1,4"])
    assert result.exit_code == 2 and "paper trials 1, 2 or 3" in result.output
    assert not (tmp_path / "budget.json").exists()
