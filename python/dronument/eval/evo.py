# SPDX-License-Identifier: BSD-3-Clause
"""Trajectory metrics with the conventions of the `evo` package: absolute pose error (APE) after
a least-squares (Umeyama) alignment and relative pose error (RPE) over path-length deltas, on
4 x 4 poses; readers for KITTI pose files."""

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


def path_pairs(poses: ArrayLike, delta_m: float) -> list[tuple[int, int]]:
    """Consecutive index pairs about `delta_m` of travelled path apart: a pose closes a segment
    when the path since the last one reaches delta_m (the path then restarts from zero)."""
    p = _poses(poses, "poses")[:, :3, 3]
    if not delta_m > 0:
        raise ValueError(f"delta_m must be positive, got {delta_m}")
    steps = np.r_[0.0, np.linalg.norm(np.diff(p, axis=0), axis=1)]
    ids, path = [], 0.0
    for i, step in enumerate(steps):
        path += step
        if path >= delta_m:
            ids.append(i)
            path = 0.0
    return list(zip(ids, ids[1:]))


def rpe_translation(
    reference: ArrayLike, estimate: ArrayLike, delta_m: float, pairs_from: str = "estimate"
) -> FloatArray:
    """Relative pose errors (translation part, metres) over consecutive pairs `delta_m` of path
    apart: |trans((Q_i^-1 Q_j)^-1 (P_i^-1 P_j))| for reference Q and estimate P. As evo does,
    the pairs are chosen along the estimate's path by default (`pairs_from="reference"` uses
    the reference's)."""
    ref, est = _poses(reference, "reference"), _poses(estimate, "estimate")
    if len(ref) != len(est):
        raise ValueError(
            f"reference and estimate need the same number of poses ({len(ref)} vs {len(est)})"
        )
    if pairs_from not in ("estimate", "reference"):
        raise ValueError(f"pairs_from must be 'estimate' or 'reference', got {pairs_from!r}")
    pairs = path_pairs(est if pairs_from == "estimate" else ref, delta_m)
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
    """Index pairs (reference, estimate) of stamps matched by nearest time within `max_diff_s`, as
    evo associates TUM trajectories: each stamp of the shorter trajectory takes its nearest stamp
    in the longer one."""
    a, b = np.asarray(t_reference_s, np.float64), np.asarray(t_estimate_s, np.float64)
    if a.size == 0 or b.size == 0:
        raise ValueError("cannot associate an empty trajectory")
    swap = len(a) < len(b)
    long, short = (b, a) if swap else (a, b)
    order = np.argsort(long, kind="stable")
    sorted_long = long[order]
    k = (
        np.clip(np.searchsorted(sorted_long, short), 1, len(long) - 1)
        if len(long) > 1
        else np.zeros(len(short), int)
    )
    if len(long) > 1:
        left_closer = np.abs(short - sorted_long[k - 1]) <= np.abs(sorted_long[k] - short)
        k = np.where(left_closer, k - 1, k)
    match = order[k]
    ok = np.abs(long[match] - short) <= max_diff_s
    i_short, i_long = np.flatnonzero(ok), match[ok]
    if not len(i_short):
        raise ValueError(
            f"no stamps match within {max_diff_s} s: are both trajectories on the same clock?"
        )
    return (i_short, i_long) if swap else (i_long, i_short)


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


def evo_stats(
    t_reference_s: ArrayLike,
    reference_poses: ArrayLike,
    t_s: ArrayLike,
    p: ArrayLike,
    yaw_rad: ArrayLike,
    max_diff_s: float = 0.01,
    delta_m: float = 1.0,
) -> dict:
    """evo's APE (SE(3)-aligned) and RPE (over `delta_m` of path, not aligned) of planar-heading
    estimates against reference poses, stamps associated within `max_diff_s`: {"pairs",
    "ape_m", "rpe_m"} with ErrorStats dicts ("rpe_m" None when the path is shorter than delta_m)."""
    i_ref, i_est = associate(t_reference_s, t_s, max_diff_s)
    ref = _poses(reference_poses, "reference poses")[i_ref]
    est = poses_of(np.asarray(p, np.float64)[i_est], np.asarray(yaw_rad, np.float64)[i_est])
    try:
        rpe = ErrorStats.of(rpe_translation(ref, est, delta_m)).as_dict()
    except ValueError:
        rpe = None
    return {
        "pairs": int(len(i_est)),
        "ape_m": ErrorStats.of(ape_translation(ref, est)).as_dict(),
        "rpe_m": rpe,
    }
