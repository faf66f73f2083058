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
    # The saved results come from an evo release whose path pairs began at the first pose that
    # closes a segment (from_first_pose=False); delta 10 m, not aligned.
    rpe = ErrorStats.of(rpe_translation(gt, est, 10.0, from_first_pose=False)).as_dict()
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
    # evo 1.38.1 starts the first segment at the first pose (the default here): `evo_rpe kitti
    # KITTI_00_gt.txt KITTI_00_{ORB,SPTAM}.txt --delta 10 --delta_unit m`, stats.json of
    # --save_results.
    evo_1_38 = {"ORB": 0.23676346946465107, "SPTAM": 0.28161332323878435}
    rpe_now = ErrorStats.of(rpe_translation(gt, est, 10.0)).rmse
    assert rpe_now == pytest.approx(evo_1_38[estimate], rel=1e-6)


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


# 6-DoF pairs built from the shared UAV flights (real attitudes) with known perturbations, and
# evo's own figures for them. The figures were computed with evo 1.38.1 (numpy 2.4.6) on the TUM
# files that `uav_pair` writes, with
#   evo_ape tum ref.tum est.tum --align --save_results ape.zip
#   evo_rpe tum ref.tum est.tum --delta D --delta_unit m --save_results rpe.zip
# (default association: nearest time within 0.01 s), copied from stats.json in those archives;
# "pairs" is evo's count of matched stamps ("Found N of max. M possible matching timestamps"),
# "n" the length of its RPE error array. For the 4-DoF case evo was run on the reference with
# its roll and pitch zeroed (`heading_poses`), which is what the 4-DoF comparison computes; on
# the full reference, evo gives RPE rmse 0.13515946265030226 m (delta 1 m) and
# 0.22335134326724326 m (delta 5 m) for that estimate, its missing attitude counted as error.
EVO_FIGURES = {
    "noise": {
        "pairs": 1254,
        "ape": {
            "rmse": 0.08642055264166307,
            "mean": 0.07949080521782806,
            "max": 0.20664322282205555,
        },
        "rpe": {
            1.0: {
                "n": 338,
                "rmse": 0.12644202962402895,
                "mean": 0.11593877017617123,
                "max": 0.35603863089420584,
            },
            5.0: {
                "n": 77,
                "rmse": 0.16976893854441572,
                "mean": 0.15399323356645592,
                "max": 0.38108053965686245,
            },
        },
    },
    "offset": {
        "pairs": 429,
        "ape": {
            "rmse": 0.05209142171973609,
            "mean": 0.04809220262005048,
            "max": 0.11275854544200914,
        },
        "rpe": {
            1.0: {
                "n": 219,
                "rmse": 0.10508793469166093,
                "mean": 0.09701564621478985,
                "max": 0.2219737536735221,
            },
            5.0: {
                "n": 55,
                "rmse": 0.2603647131365124,
                "mean": 0.24184789462224798,
                "max": 0.41755136537200943,
            },
        },
    },
    "4dof": {
        "pairs": 1076,
        "ape": {
            "rmse": 0.08651005476476771,
            "mean": 0.08016648708970867,
            "max": 0.2060198056117325,
        },
        "rpe": {
            1.0: {
                "n": 280,
                "rmse": 0.12781042260244774,
                "mean": 0.1180836520181785,
                "max": 0.2709491363226647,
            },
            5.0: {
                "n": 63,
                "rmse": 0.14534780558074833,
                "mean": 0.13661725549324555,
                "max": 0.29377144727537774,
            },
        },
    },
    "repeated": {
        "pairs": 1254,
        "ape": {
            "rmse": 0.09221845944490761,
            "mean": 0.08238320094643134,
            "max": 0.3416779460442685,
        },
        "rpe": {
            1.0: {
                "n": 339,
                "rmse": 0.1348194843574208,
                "mean": 0.12242946792485673,
                "max": 0.4042837527140238,
            },
            5.0: {
                "n": 76,
                "rmse": 0.17664381064225992,
                "mean": 0.155009808064839,
                "max": 0.39935796161322457,
            },
        },
    },
}

UAV_FLIGHT = "uav_trajectories/subt_finals/{}/trajectory_groundtruth.txt"


def _qmul(a, b):
    """Hamilton products of quaternions (x, y, z, w), broadcast over leading axes."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, np.float64), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, np.float64), -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def _q_rotvec(v):
    """Quaternions (x, y, z, w) of N x 3 rotation vectors (rad)."""
    v = np.atleast_2d(np.asarray(v, np.float64))
    angle = np.linalg.norm(v, axis=1, keepdims=True)
    axis = np.divide(v, angle, out=np.zeros_like(v), where=angle > 0)
    return np.c_[axis * np.sin(angle / 2), np.cos(angle / 2)]


def _write_rows(path, t, p, q):
    np.savetxt(path, np.c_[t, p, q], fmt="%.17g", header="timestamp x y z qx qy qz qw")
    return path


def uav_pair(data, case: str, folder):
    """(reference, estimate) TUM files of one case, written into `folder`; the reference is a
    shared UAV flight as recorded unless said otherwise:

    - "noise": uav21_2; the estimate is every pose 3 ms late, positions with N(0, 5 cm) noise
      per axis and attitudes turned by N(0, 0.02 rad) rotation vectors (seed 1).
    - "offset": uav22_3; the estimate has every second pose, in another frame (30 deg
      of yaw, shifted by (5, -3, 1) m) with a constant body rotation (roll 2, pitch -3, yaw
      1.5 deg: a mounting misalignment), N(0, 3 cm) position and N(0, 0.005 rad) attitude noise
      (seed 2).
    - "4dof": uav21_5; the estimate has position noise N(0, 5 cm), a heading N(0, 0.01 rad) off
      the reference's and roll = pitch = 0 (seed 3).
    - "repeated": uav21_2 with repeated stamps in the reference: after every 40th row and after
      the last, a second row at the same stamp 0.25 m further along x and turned 5 deg in yaw;
      the estimate is every original pose at offsets of -4, 0 and +4 ms in turn, with N(0, 5 cm)
      position and N(0, 0.02 rad) attitude noise (seed 4)."""
    from dronument.core.geometry import quat_to_matrix, yaw_of_quaternion
    from dronument.io.tum import read_tum

    flight = {"noise": "uav21_2", "offset": "uav22_3", "4dof": "uav21_5", "repeated": "uav21_2"}
    t, p, q = read_tum(data / UAV_FLIGHT.format(flight[case]))
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    rng = np.random.default_rng({"noise": 1, "offset": 2, "4dof": 3, "repeated": 4}[case])
    ref = (t, p, q)
    if case == "noise":
        noise = rng.normal(0, 0.05, p.shape)
        est = (t + 0.003, p + noise, _qmul(q, _q_rotvec(rng.normal(0, 0.02, p.shape))))
    elif case == "offset":
        t, p, q = t[::2], p[::2], q[::2]
        q_world = _q_rotvec([0.0, 0.0, np.radians(30.0)])
        q_body = _qmul(
            _qmul(_q_rotvec([0, 0, np.radians(1.5)]), _q_rotvec([0, np.radians(-3.0), 0])),
            _q_rotvec([np.radians(2.0), 0, 0]),
        )
        p_est = p @ quat_to_matrix(q_world)[0].T + [5.0, -3.0, 1.0]
        q_est = _qmul(_qmul(q_world, q), q_body)
        noise = rng.normal(0, 0.03, p.shape)
        est = (t, p_est + noise, _qmul(q_est, _q_rotvec(rng.normal(0, 0.005, p.shape))))
    elif case == "4dof":
        yaw = yaw_of_quaternion(q) + rng.normal(0, 0.01, len(t))
        q_est = np.c_[np.zeros((len(t), 2)), np.sin(yaw / 2), np.cos(yaw / 2)]
        est = (t, p + rng.normal(0, 0.05, p.shape), q_est)
    else:
        rows = list(range(39, len(t), 40)) + [len(t) - 1]
        order = np.argsort(np.r_[np.arange(len(t)), np.array(rows) + 0.5], kind="stable")
        q_turn = _q_rotvec([0.0, 0.0, np.radians(5.0)])
        ref = (
            np.r_[t, t[rows]][order],
            np.r_[p, p[rows] + [0.25, 0.0, 0.0]][order],
            np.r_[q, _qmul(q[rows], q_turn)][order],
        )
        offsets = np.array([-0.004, 0.0, 0.004])[np.arange(len(t)) % 3]
        noise = rng.normal(0, 0.05, p.shape)
        est = (t + offsets, p + noise, _qmul(q, _q_rotvec(rng.normal(0, 0.02, p.shape))))
    return _write_rows(folder / "ref.tum", *ref), _write_rows(folder / "est.tum", *est)


@pytest.fixture(scope="module")
def uav_data(shared_data):
    if not (shared_data / UAV_FLIGHT.format("uav21_2")).is_file():
        pytest.skip("the SubT UAV trajectories are not in the shared data")
    return shared_data


@pytest.mark.parametrize("case", ["noise", "offset", "4dof", "repeated"])
def test_6dof_and_4dof_ape_and_rpe_reproduce_evo(uav_data, tmp_path, case):
    from dronument.eval.evo import evo_pose_stats
    from dronument.io.tum import read_tum_poses

    figures = EVO_FIGURES[case]
    t_ref, ref = read_tum_poses(uav_pair(uav_data, case, tmp_path)[0])
    t_est, est = read_tum_poses(tmp_path / "est.tum")
    for delta, expected in figures["rpe"].items():
        stats = evo_pose_stats(t_ref, ref, t_est, est, max_diff_s=0.01, delta_m=delta)
        assert stats["dof"] == (4 if case == "4dof" else 6)
        assert stats["pairs"] == figures["pairs"]
        for key, value in figures["ape"].items():
            assert stats["ape_m"][key] == pytest.approx(value, rel=1e-6), ("APE", key)
        rpe = stats["rpe_m"]
        assert round(rpe["sse"] / rpe["rmse"] ** 2) == expected["n"]
        for key in ("rmse", "mean", "max"):
            assert rpe[key] == pytest.approx(expected[key], rel=1e-6), ("RPE", delta, key)


def test_evaluate_command_reports_the_dof_and_takes_repeated_stamps(uav_data, tmp_path):
    from dronument.cli import app
    from typer.testing import CliRunner

    runner = CliRunner()
    for case in ("repeated", "4dof"):
        folder = tmp_path / case
        folder.mkdir()
        ref, est = uav_pair(uav_data, case, folder)
        fused = est.rename(folder / "run_fused.tum")
        result = runner.invoke(app, ["evaluate", str(ref), str(fused), "-o", str(folder / "out")])
        assert result.exit_code == 0, result.output
        evo = json.loads((folder / "out" / "metrics.json").read_text())["evo"]["fused"]
        figures = EVO_FIGURES[case]
        assert evo["pairs"] == figures["pairs"]
        assert evo["ape_m"]["rmse"] == pytest.approx(figures["ape"]["rmse"], rel=1e-6)
        assert evo["rpe_m"]["rmse"] == pytest.approx(figures["rpe"][1.0]["rmse"], rel=1e-6)
        if case == "repeated":
            assert evo["dof"] == 6 and "fused (6-DoF)" in result.output
            assert "reference: 32 repeated stamps" in result.output
        else:
            assert evo["dof"] == 4 and "fused (4-DoF)" in result.output
            assert "reference's roll and pitch dropped" in result.output


def test_association_follows_evo_on_repeated_and_unsorted_stamps():
    from dronument.eval.evo import associate

    # Index pairs from evo 1.38.1's `sync.associate_trajectories(ref, est, max_diff=0.01)` on
    # trajectories with these stamps. Reference longer, sorted, with repeats: a stamp at or after
    # a run takes its last row, one before it its first, one equal to the final run the row
    # before the last.
    i_ref, i_est = associate([0, 1, 1, 1, 2, 3, 3], [0.996, 1.0, 1.004, 2.0, 3.0, 3.004])
    assert i_ref.tolist() == [1, 3, 3, 4, 5, 6] and i_est.tolist() == [0, 1, 2, 3, 4, 5]
    # Reference shorter: each of its rows, repeated or not, takes one estimate.
    i_ref, i_est = associate([1.0, 1.0, 2.0], [0.0, 0.5, 1.0, 1.5, 2.0, 2.5])
    assert i_ref.tolist() == [0, 1, 2] and i_est.tolist() == [2, 2, 4]
    # Unsorted longer trajectory: the first nearest row in file order.
    i_ref, i_est = associate([0, 2, 1, 1, 3, 2.0], [1.0, 2.0, 2.004])
    assert i_ref.tolist() == [2, 1, 1] and i_est.tolist() == [0, 1, 2]


def test_dof_of_estimates_and_evo_stats_refuse_bad_input():
    from dronument.eval.evo import dof_of, evo_stats, poses_of

    t = np.arange(20.0)
    p = np.c_[t, np.zeros((20, 2))]
    assert dof_of(poses_of(p, yaw_rad=0.1 * t)) == 4
    tilted = np.c_[np.full(20, np.sin(0.01)), np.zeros((20, 2)), np.full(20, np.cos(0.01))]
    assert dof_of(poses_of(p, q_xyzw=tilted)) == 6
    ref = poses_of(p, yaw_rad=np.zeros(20))
    assert evo_stats(t, ref, t, p, np.zeros(20))["dof"] == 4
    assert evo_stats(t, ref, t, p, q_xyzw=tilted)["dof"] == 6
    with pytest.raises(ValueError, match="either as headings or as quaternions"):
        evo_stats(t, ref, t, p)
    with pytest.raises(ValueError, match="differ in number"):
        evo_stats(t[:5], ref, t, p, np.zeros(20))
    with pytest.raises(ValueError, match="no stamps match"):
        evo_stats(t, ref, t + 0.5, p, np.zeros(20))
