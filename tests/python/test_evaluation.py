# SPDX-License-Identifier: BSD-3-Clause
"""Trajectory metrics reproduce the evo package's own saved results on KITTI-00."""

from __future__ import annotations

import json
import zipfile

import numpy as np
import pytest

from dronument.evaluation import ErrorStats, ape_translation, read_kitti, rpe_translation, umeyama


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
    expected = {"ORB": (1.3034497145650266, 0.22626134329310163), "SPTAM": (3.738487907582613, 0.27607109043606004)}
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
