# SPDX-License-Identifier: BSD-3-Clause
"""Trajectory metrics with the conventions of the `evo` package (checked against evo 1.38.1):
absolute pose error (APE) after a least-squares (Umeyama) alignment and relative pose error (RPE)
over path-length deltas, on 4 x 4 poses, with evo's association of stamps. Estimates with an
attitude are compared in 6 DoF; estimates without roll and pitch (4-DoF: position and heading)
are compared against the reference's position and heading only."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument.core.geometry import quat_to_matrix

FloatArray = NDArray[np.float64]
PathLike = Union[str, Path]


@dataclass(frozen=True)
class ErrorStats:
    """Summary of an error array (metres)."""

    rmse: float
    mean: float
    median: float
    std: float
    min: float
    max: float
    sse: float

    @classmethod
    def of(cls, errors: ArrayLike) -> "ErrorStats":
        e = np.asarray(errors, np.float64)
        if e.size == 0:
            raise ValueError("no errors to summarize: the trajectories share no poses or pairs")
        return cls(
            rmse=float(np.sqrt(np.mean(e**2))),
            mean=float(e.mean()),
            median=float(np.median(e)),
            std=float(e.std()),
            min=float(e.min()),
            max=float(e.max()),
            sse=float(np.sum(e**2)),
        )

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def _poses(poses: ArrayLike, name: str) -> FloatArray:
    p = np.asarray(poses, np.float64)
    if p.ndim != 3 or p.shape[1:] != (4, 4) or len(p) == 0:
        raise ValueError(f"{name} must be N x 4 x 4 poses, got shape {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError(f"{name} has NaN or infinite entries")
    return p


def umeyama(
    source: ArrayLike, target: ArrayLike, with_scale: bool = False
) -> tuple[FloatArray, FloatArray, float]:
    """Rotation R, translation t and scale s minimizing sum |target - (s R source + t)|^2
    (Umeyama 1991) for N x 3 point sets in correspondence."""
    x, y = np.asarray(source, np.float64), np.asarray(target, np.float64)
    if x.shape != y.shape or x.ndim != 2 or x.shape[1] != 3 or len(x) < 3:
        raise ValueError("umeyama needs two N x 3 point sets of equal size, N >= 3")
    mx, my = x.mean(axis=0), y.mean(axis=0)
    xc, yc = x - mx, y - my
    cov = yc.T @ xc / len(x)
    U, d, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    s = float(np.trace(np.diag(d) @ S) / np.mean(np.sum(xc**2, axis=1))) if with_scale else 1.0
    return R, my - s * R @ mx, s


def ape_translation(reference: ArrayLike, estimate: ArrayLike, align: bool = True) -> FloatArray:
    """Per-pose translation errors |t_ref - t_est| (metres) of poses in correspondence, after
    aligning the estimate to the reference (rigid, SE(3)) when `align`."""
    ref, est = _poses(reference, "reference"), _poses(estimate, "estimate")
    if len(ref) != len(est):
        raise ValueError(
            f"reference and estimate need the same number of poses ({len(ref)} vs {len(est)})"
        )
    p_est = est[:, :3, 3]
    if align:
        R, t, _ = umeyama(p_est, ref[:, :3, 3])
        p_est = p_est @ R.T + t
    return np.linalg.norm(ref[:, :3, 3] - p_est, axis=1)


def path_pairs(
    poses: ArrayLike, delta_m: float, from_first_pose: bool = True
) -> list[tuple[int, int]]:
    """Consecutive index pairs about `delta_m` of travelled path apart, as evo's
    `filter_pairs_by_path` chooses them: a pose closes a segment when the path since the last one
    reaches delta_m (the path then restarts from zero). The first segment starts at the first
    pose, as in evo 1.38; `from_first_pose=False` starts it at the first pose that closes a
    segment, as earlier evo releases did (those that saved the KITTI-00 results of the shared
    data)."""
    p = _poses(poses, "poses")[:, :3, 3]
    if not delta_m > 0:
        raise ValueError(f"delta_m must be positive, got {delta_m}")
    steps = np.r_[0.0, np.linalg.norm(np.diff(p, axis=0), axis=1)]
    ids, path = ([0] if from_first_pose else []), 0.0
    for i, step in enumerate(steps[1:] if from_first_pose else steps, start=int(from_first_pose)):
        path += step
        if path >= delta_m:
            ids.append(i)
            path = 0.0
    return list(zip(ids, ids[1:]))


def rpe_translation(
    reference: ArrayLike,
    estimate: ArrayLike,
    delta_m: float,
    pairs_from: str = "estimate",
    from_first_pose: bool = True,
) -> FloatArray:
    """Relative pose errors (translation part, metres) over consecutive pairs `delta_m` of path
    apart: |trans((Q_i^-1 Q_j)^-1 (P_i^-1 P_j))| for reference Q and estimate P. As evo does,
    the pairs are chosen along the estimate's path by default (`pairs_from="reference"` uses
    the reference's); `from_first_pose` as in :func:`path_pairs`."""
    ref, est = _poses(reference, "reference"), _poses(estimate, "estimate")
    if len(ref) != len(est):
        raise ValueError(
            f"reference and estimate need the same number of poses ({len(ref)} vs {len(est)})"
        )
    if pairs_from not in ("estimate", "reference"):
        raise ValueError(f"pairs_from must be 'estimate' or 'reference', got {pairs_from!r}")
    pairs = path_pairs(est if pairs_from == "estimate" else ref, delta_m, from_first_pose)
    if not pairs:
        raise ValueError(f"delta_m = {delta_m} m gives no pairs: the path is shorter")
    i, j = np.array(pairs).T
    d_ref = np.linalg.inv(ref[i]) @ ref[j]
    d_est = np.linalg.inv(est[i]) @ est[j]
    return np.linalg.norm((np.linalg.inv(d_ref) @ d_est)[:, :3, 3], axis=1)


def yaw_of(poses: ArrayLike) -> FloatArray:
    """Headings (rad) of N x 4 x 4 poses: the rotation's z-y-x yaw."""
    p = _poses(poses, "poses")
    return np.arctan2(p[:, 1, 0], p[:, 0, 0])


def associate(
    t_reference_s: ArrayLike, t_estimate_s: ArrayLike, max_diff_s: float = 0.01
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Index pairs (reference, estimate) of stamps matched by nearest time within `max_diff_s`,
    as evo's `associate_trajectories` (nearest-time method, no offset) pairs them: each stamp of
    the trajectory with fewer poses (the estimate when both have as many) takes one stamp of the
    other, so no stamp of the shorter one is paired twice while a stamp of the longer one may be.

    Repeated stamps are kept, not refused. A repeated stamp in the shorter trajectory gives one
    pair per repetition. In the longer trajectory, when its stamps never decrease, the match is
    evo's binary search: the first stamp later than the one to match (`searchsorted`, side
    "right") against the one before it, the later one winning only when strictly nearer. Of a run
    of equal stamps, a stamp equal to them or after them therefore takes the last of the run and a
    stamp before them the first; at the very end of the file, a stamp equal to the final run takes
    the pose before the final one. When the longer trajectory's stamps decrease somewhere, each
    stamp takes the first of its nearest stamps in file order (evo's linear search)."""
    a, b = np.asarray(t_reference_s, np.float64), np.asarray(t_estimate_s, np.float64)
    if a.ndim != 1 or b.ndim != 1:
        raise ValueError(f"stamps must be 1-D arrays, got shapes {a.shape} and {b.shape}")
    if a.size == 0 or b.size == 0:
        raise ValueError("cannot associate an empty trajectory")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError("cannot associate NaN or infinite stamps")
    reference_shorter = len(b) > len(a)
    short, long = (a, b) if reference_shorter else (b, a)
    if np.all(np.diff(long) >= 0):
        k = np.minimum(np.searchsorted(long, short, side="right"), len(long) - 1)
        diff_ub = long[k] - short
        diff_lb = np.where(k > 0, short - long[np.maximum(k - 1, 0)], np.inf)
        in_span = (short >= long[0] - max_diff_s) & (short <= long[-1] + max_diff_s)
        take_ub = (diff_ub <= max_diff_s) & (diff_ub < diff_lb)
        take_lb = ~take_ub & (diff_lb <= max_diff_s) & (diff_lb <= diff_ub)
        ok = in_span & (take_ub | take_lb)
        match = np.where(take_ub, k, k - 1)
    else:
        match = np.array([int(np.argmin(np.abs(long - s))) for s in short], dtype=np.int64)
        ok = np.abs(long[match] - short) <= max_diff_s
    i_short, i_long = np.flatnonzero(ok), match[ok].astype(np.int64)
    if not len(i_short):
        raise ValueError(
            f"no stamps match within {max_diff_s} s: are both trajectories on the same clock?"
        )
    return (i_short, i_long) if reference_shorter else (i_long, i_short)


def poses_of(
    p: ArrayLike, yaw_rad: Optional[ArrayLike] = None, q_xyzw: Optional[ArrayLike] = None
) -> FloatArray:
    """N x 4 x 4 poses from positions and either headings (roll and pitch zero) or unit
    quaternions (x, y, z, w)."""
    p = np.asarray(p, np.float64).reshape(-1, 3)
    out = np.tile(np.eye(4), (len(p), 1, 1))
    if q_xyzw is not None:
        out[:, :3, :3] = quat_to_matrix(np.asarray(q_xyzw, np.float64).reshape(-1, 4))
    elif yaw_rad is not None:
        c, s = np.cos(np.asarray(yaw_rad, np.float64)), np.sin(np.asarray(yaw_rad, np.float64))
        out[:, 0, 0], out[:, 0, 1], out[:, 1, 0], out[:, 1, 1] = c, -s, s, c
    out[:, :3, 3] = p
    return out


def tilt_of(poses: ArrayLike) -> FloatArray:
    """Tilts (rad) of N x 4 x 4 poses: the angle between the body's z axis and the world's."""
    p = _poses(poses, "poses")
    return np.arctan2(np.hypot(p[:, 0, 2], p[:, 1, 2]), p[:, 2, 2])


def dof_of(poses: ArrayLike, tilt_tol_rad: float = 1e-6) -> int:
    """6 for poses with an attitude, 4 for poses whose roll and pitch are zero throughout (tilt
    within `tilt_tol_rad`): position and heading only, as the localizer's tracks."""
    return 4 if np.all(tilt_of(poses) <= tilt_tol_rad) else 6


def heading_poses(poses: ArrayLike) -> FloatArray:
    """The poses with their roll and pitch dropped: same positions, rotation the heading (yaw)
    about the world's z axis."""
    p = _poses(poses, "poses")
    return poses_of(p[:, :3, 3], yaw_of(p))


def evo_pose_stats(
    t_reference_s: ArrayLike,
    reference_poses: ArrayLike,
    t_s: ArrayLike,
    estimate_poses: ArrayLike,
    max_diff_s: float = 0.01,
    delta_m: float = 1.0,
) -> dict:
    """evo's APE (translation, SE(3)-aligned, as `evo_ape tum REF EST --align`) and RPE
    (translation part over `delta_m` of path, not aligned, as `evo_rpe tum REF EST --delta
    DELTA --delta_unit m`) of estimate poses against reference poses, stamps associated within
    `max_diff_s` as :func:`associate` does.

    An estimate with an attitude is compared in 6 DoF: both full poses, which is what evo
    computes. A 4-DoF estimate (roll and pitch zero throughout, see :func:`dof_of`) carries no
    attitude to compare, so the reference's roll and pitch are dropped too and the relative
    poses compare positions and headings: evo's figures for the reference with its roll and
    pitch zeroed. The APE depends on positions alone and is the same either way.

    Returns {"dof", "pairs", "ape_m", "rpe_m"} with ErrorStats dicts ("rpe_m" None when the path
    is shorter than delta_m)."""
    t_ref = np.asarray(t_reference_s, np.float64)
    t_est = np.asarray(t_s, np.float64)
    ref_all = _poses(reference_poses, "reference poses")
    est_all = _poses(estimate_poses, "estimate poses")
    if len(t_ref) != len(ref_all) or len(t_est) != len(est_all):
        raise ValueError(
            f"stamps and poses differ in number (reference {len(t_ref)} vs {len(ref_all)}, "
            f"estimate {len(t_est)} vs {len(est_all)})"
        )
    i_ref, i_est = associate(t_ref, t_est, max_diff_s)
    ref, est = ref_all[i_ref], est_all[i_est]
    dof = dof_of(est)
    if dof == 4:
        ref = heading_poses(ref)
    try:
        rpe = ErrorStats.of(rpe_translation(ref, est, delta_m)).as_dict()
    except ValueError:
        rpe = None
    return {
        "dof": dof,
        "pairs": int(len(i_est)),
        "ape_m": ErrorStats.of(ape_translation(ref, est)).as_dict(),
        "rpe_m": rpe,
    }


def evo_stats(
    t_reference_s: ArrayLike,
    reference_poses: ArrayLike,
    t_s: ArrayLike,
    p: ArrayLike,
    yaw_rad: Optional[ArrayLike] = None,
    max_diff_s: float = 0.01,
    delta_m: float = 1.0,
    q_xyzw: Optional[ArrayLike] = None,
) -> dict:
    """:func:`evo_pose_stats` of estimates given as positions and either unit quaternions
    (x, y, z, w; 6-DoF unless their roll and pitch are zero) or headings (4-DoF)."""
    if (yaw_rad is None) == (q_xyzw is None):
        raise ValueError("give the estimates' attitude either as headings or as quaternions")
    est = poses_of(p, yaw_rad=yaw_rad, q_xyzw=q_xyzw)
    return evo_pose_stats(t_reference_s, reference_poses, t_s, est, max_diff_s, delta_m)
