# SPDX-License-Identifier: BSD-3-Clause
"""The pipeline on real 2-D laser logs (CARMEN): MCL from an unknown start, then the local
refinement and the filter, in a map extruded from the other half of the scans. The reference
is the logs' SLAM-corrected poses (not ground truth)."""

from __future__ import annotations

import numpy as np
import pytest
from dronument.eval.real_data import RealLogSettings, localize_log, pose_trajectory, scan_times
from dronument.io.carmen import read_carmen


@pytest.fixture(scope="module")
def carmen(shared_data):
    folder = shared_data / "carmen"
    if not (folder / "belgioioso-corrected.log.gz").is_file():
        pytest.skip("the CARMEN logs are not in the shared data")
    return folder


@pytest.mark.parametrize("name", ["belgioioso", "intel"])
def test_real_scans_localize_from_an_unknown_start(carmen, name):
    run, result, flight = localize_log(
        carmen / f"{name}-corrected.log.gz", RealLogSettings(), seed=0
    )
    assert flight.meta["real_scans"] and run.scans_localized + run.scans_map == len(
        read_carmen(carmen / f"{name}-corrected.log.gz")
    )
    assert (
        run.converged_after_scans is not None and run.converged_after_scans <= 40
    )  # global convergence
    assert run.rmse_lateral_m <= 0.05 and run.rmse_yaw_deg <= 1.0  # the targets
    assert run.scans_over_0p3_m == 0  # no divergence over the whole log
    assert run.icp_accepted_share > 0.5


def test_the_motion_passes_through_the_poses_and_stays_level():
    pose = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.5], [2.0, 1.0, 1.5], [2.0, 2.0, 4.0]])
    t = scan_times(pose, speed_mps=0.5, yaw_rate_rps=1.0, min_interval_s=0.1)
    assert np.allclose(
        np.diff(t), [2.0, np.hypot(1, 1) / 0.5, 2.5 / 1.0]
    )  # the last step is a turn
    traj = pose_trajectory(t, pose, height_m=1.0)
    assert traj.level
    for ti, p in zip(t, pose):
        k = np.argmin(np.abs(traj.t_s - ti))
        assert abs(traj.t_s[k] - ti) < 0.006
        assert (
            np.allclose(traj.p_world[k, :2], p[:2], atol=0.02)
            and abs(traj.yaw_rad[k] - p[2]) < 0.02
        )
    assert np.allclose(traj.p_world[:, 2], 1.0) and np.allclose(
        traj.v_world[[0, -1]], 0.0, atol=0.01
    )  # still at both ends


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match="split"):
        RealLogSettings(split="thirds")
    with pytest.raises(ValueError, match="height"):
        RealLogSettings(height_m=2.9, ceiling_z_m=3.0)
    with pytest.raises(ValueError, match="speed_mps"):
        RealLogSettings(speed_mps=0.0)


def test_the_command_names_a_missing_log(tmp_path):
    from dronument.cli import app
    from typer.testing import CliRunner

    result = CliRunner().invoke(
        app, ["real-data", str(tmp_path / "none.log.gz"), "-o", str(tmp_path / "out")]
    )
    assert result.exit_code == 2 and "none.log.gz" in result.output
    assert not (tmp_path / "out" / "real_data.md").exists()  # nothing half-written
