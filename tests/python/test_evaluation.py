# SPDX-License-Identifier: BSD-3-Clause
"""Trajectory metrics reproduce the evo package's own saved results on KITTI-00."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest
from dronument.eval.evo import ErrorStats, ape_translation, rpe_translation, umeyama
from dronument.io.tum import read_kitti


@pytest.fixture(scope="module")
def kitti(shared_data):
    folder = shared_data / "evo"
    if not (folder / "KITTI_00_gt.txt").is_file():
        pytest.skip("evo's KITTI-00 files are not in the shared data")
    return folder


def saved_stats(folder, name: str) -> dict:
    return json.loads(zipfile.ZipFile(folder / "res_files" / f"{name}.zip").read("stats.json"))


@pytest.mark.parametrize("estimate, prefix", [("ORB", "orb"), ("SPTAM", "sptam")])
def test_ape_and_rpe_match_evo_to_1e_6(kitti, estimate, prefix):
    gt = read_kitti(kitti / "KITTI_00_gt.txt")
    est = read_kitti(kitti / f"KITTI_00_{estimate}.txt")
    ape = ErrorStats.of(ape_translation(gt, est)).as_dict()  # SE(3) Umeyama-aligned
    rpe = ErrorStats.of(rpe_translation(gt, est, 10.0)).as_dict()  # delta 10 m, not aligned
    for key, value in saved_stats(kitti, f"{prefix}_ape").items():
        assert ape[key] == pytest.approx(value, rel=1e-6), key
    # Per pair, the relative errors differ from evo's by below 5e-7 m (evo rebuilds rotations
    # from quaternions; the files' 7-digit matrices are not exactly orthonormal): the sums agree
    # to 1e-6 relative, the smallest single errors to 1e-4.
    for key, value in saved_stats(kitti, f"{prefix}_rpe").items():
        assert rpe[key] == pytest.approx(value, rel=1e-4 if key in ("min", "median") else 1e-6), key
    expected = {
        "ORB": (1.3034497145650266, 0.22626134329310163),
        "SPTAM": (3.738487907582613, 0.27607109043606004),
    }
    assert ape["rmse"] == pytest.approx(expected[estimate][0], rel=1e-6)
    assert rpe["rmse"] == pytest.approx(expected[estimate][1], rel=1e-6)


def test_umeyama_recovers_a_known_motion_and_metrics_refuse_bad_input():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(50, 3))
    angle = 0.7
    R = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    R_fit, t_fit, s_fit = umeyama(x, 2.0 * x @ R.T + [1.0, -2.0, 3.0], with_scale=True)
    np.testing.assert_allclose(R_fit, R, atol=1e-12)
    np.testing.assert_allclose(t_fit, [1.0, -2.0, 3.0], atol=1e-12)
    assert s_fit == pytest.approx(2.0)
    poses = np.tile(np.eye(4), (5, 1, 1))
    with pytest.raises(ValueError, match="same number"):
        ape_translation(poses, poses[:4])
    bad = poses.copy()
    bad[2, 0, 3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ape_translation(poses, bad)
    with pytest.raises(ValueError, match="no pairs"):
        rpe_translation(poses, poses, 10.0)
    with pytest.raises(ValueError, match="4 x 4"):
        ape_translation(np.zeros((3, 3)), np.zeros((3, 3)))


def _reference(n=501, rate_hz=10.0):
    from dronument.eval.reference import Reference

    t = np.arange(n) / rate_hz
    p = np.c_[0.5 * t, np.sin(0.2 * t), 1.0 + 0.0 * t]  # 0.5 m/s along x plus a slow sway
    return Reference(t, p, 0.05 * t)


def test_table_metrics_of_known_errors_and_reference_outages():
    from dronument.eval.paper_table import evaluate_tracks, stage_errors

    ref = _reference()
    t = np.arange(0.05, 50.0, 0.01)
    valid, p, yaw = ref.at(t)
    assert valid.all()
    # A constant 3-4-0 cm offset and a 2-degree heading error: RMSE and max are exactly those.
    trial = evaluate_tracks(
        "run", {"fused": (t, p + [0.03, 0.04, 0.0], yaw + np.radians(2.0))}, ref
    )
    fused = trial.stages["fused"]
    assert fused.rmse_translation_m == pytest.approx(0.05, rel=1e-9)
    assert fused.max_translation_error_m == pytest.approx(0.05, rel=1e-9)
    assert fused.rmse_yaw_deg == pytest.approx(2.0, rel=1e-6) and fused.samples == len(t)
    # Motion: length, average and peak speed of the reference.
    speed = np.hypot(0.5, 0.2 * np.cos(0.2 * ref.t_s))
    assert trial.max_velocity_mps == pytest.approx(speed.max(), rel=1e-3)
    assert trial.avg_velocity_mps == pytest.approx(trial.length_m / 50.0)
    # An outage from 20 to 25 s: estimates inside it are not judged, even wildly wrong ones.
    gap = ref.without([(20.01, 24.99)])
    assert gap.outages() == [(pytest.approx(20.0), pytest.approx(25.0))]
    wrong = p.copy()
    inside = (t > 20.0) & (t < 25.0)
    wrong[inside] += 5.0
    errors = stage_errors(t, wrong, yaw, gap)
    assert len(errors.t_s) == len(t) - inside.sum() and np.abs(errors.error_m).max() < 1e-9
    assert gap.motion()["length_m"] == pytest.approx(
        ref.motion()["length_m"], rel=1e-3
    )  # chord across the gap
    # Estimates before or after the reference are left out too.
    assert len(stage_errors(t + 100.0, p, yaw, ref).t_s) == 0


def test_reference_and_estimates_refuse_bad_input():
    from dronument.eval.paper_table import stage_errors
    from dronument.eval.reference import Reference

    t = np.arange(5.0)
    with pytest.raises(ValueError, match="does not increase"):
        Reference(t[::-1], np.zeros((5, 3)), np.zeros(5))
    with pytest.raises(ValueError, match="N x 3"):
        Reference(t, np.zeros((5, 2)), np.zeros(5))
    with pytest.raises(ValueError, match="NaN"):
        Reference(t, np.full((5, 3), np.nan), np.zeros(5))
    with pytest.raises(ValueError, match="at least two"):
        Reference(t[:1], np.zeros((1, 3)), np.zeros(1))
    ref = Reference(t, np.zeros((5, 3)), np.zeros(5))
    with pytest.raises(ValueError, match="backwards"):
        stage_errors([1.0, 0.5], np.zeros((2, 3)), np.zeros(2), ref)
    with pytest.raises(ValueError, match="NaN"):
        stage_errors([1.0, 2.0], np.full((2, 3), np.nan), np.zeros(2), ref)


def test_tum_files_round_trip_and_associate_like_evo(tmp_path):
    from dronument.eval.evo import associate, yaw_of
    from dronument.eval.paper_table import read_estimates
    from dronument.io.tum import read_tum_poses as read_tum
    from dronument.io.tum import write_tum

    t = np.linspace(0.0, 10.0, 101)
    p = np.c_[t, -t, 0.1 * t]
    yaw = np.linspace(-3.0, 3.0, 101)
    path = write_tum(tmp_path / "run_fused.tum", t, p, yaw)
    t2, poses = read_tum(path)
    np.testing.assert_allclose(t2, t, atol=1e-9)
    np.testing.assert_allclose(poses[:, :3, 3], p, atol=1e-9)
    np.testing.assert_allclose(yaw_of(poses), yaw, atol=1e-8)
    np.testing.assert_allclose(read_estimates(path)[2], yaw, atol=1e-8)
    # Nearest stamps within max_diff, from the shorter trajectory's side.
    i_ref, i_est = associate(t, t[::10] + 0.004, max_diff_s=0.01)
    np.testing.assert_array_equal(i_ref, np.arange(0, 101, 10))
    np.testing.assert_array_equal(i_est, np.arange(11))
    with pytest.raises(ValueError, match="no stamps match"):
        associate(t, t + 0.05, max_diff_s=0.01)  # midway between the stamps
    (tmp_path / "bad.tum").write_text("0 1 2 3\n")
    with pytest.raises(ValueError, match="8 finite numbers"):
        read_tum(tmp_path / "bad.tum")
    (tmp_path / "zero.tum").write_text("0 1 2 3 0 0 0 0\n")
    with pytest.raises(ValueError, match="zero quaternion"):
        read_tum(tmp_path / "zero.tum")
    with pytest.raises(FileNotFoundError):
        read_tum(tmp_path / "none.tum")
    (tmp_path / "x.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="lacks the columns"):
        read_estimates(tmp_path / "x.csv")


def test_nees_of_a_consistent_gaussian_is_its_dimension():
    from dronument.eval.paper_table import nees

    rng = np.random.default_rng(0)
    P = np.diag([0.01, 0.04, 0.0025, 0.0001])
    e = rng.multivariate_normal(np.zeros(4), P, size=20000)
    v = nees(e, np.broadcast_to(P, (len(e), 4, 4)))
    assert v.mean() == pytest.approx(4.0, rel=0.03)
    with pytest.raises(ValueError, match="NEES needs"):
        nees(e, P)
