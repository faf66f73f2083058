# SPDX-License-Identifier: BSD-3-Clause
"""The paper's accuracy table ("Localization Precision Analysis"), per trial and per stage:
trajectory length, average and maximum linear velocity of the reference, and the RMSE and
maximum of the 3-D translation error and of the absolute yaw error of each stage's estimates.

Estimates are associated with the reference by timestamp: the reference is interpolated
linearly (heading unwrapped) between the two samples around each estimate. Estimates that fall
into a reference outage (two consecutive reference samples more than ``max_gap_s`` apart, as
when a tracking station loses its prism) or outside the reference's time span are left out."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument.eval.reference import Reference
from dronument.localization.status import FusedStatus, LocalStatus, MclStatus

FloatArray = NDArray[np.float64]
PathLike = Union[str, Path]
STAGES = ("global", "local", "fused")

#: The paper's Table (real flights in the church of St. Mary Magdalene in Chlumin, fused state).
PAPER_TABLE: dict[str, dict[str, float]] = {
    "trial1": {
        "length_m": 24.0548,
        "avg_velocity_mps": 0.36058,
        "max_velocity_mps": 1.586,
        "rmse_translation_m": 0.17919,
        "rmse_yaw_deg": 2.381,
        "max_translation_error_m": 0.38537,
        "max_yaw_error_deg": 6.8066,
    },
    "trial2": {
        "length_m": 45.812,
        "avg_velocity_mps": 0.485,
        "max_velocity_mps": 2.294,
        "rmse_translation_m": 0.1402,
        "rmse_yaw_deg": 2.4601,
        "max_translation_error_m": 0.5219,
        "max_yaw_error_deg": 6.92827,
    },
    "trial3": {
        "length_m": 21.163,
        "avg_velocity_mps": 0.5051,
        "max_velocity_mps": 1.734,
        "rmse_translation_m": 0.23026,
        "rmse_yaw_deg": 2.7468,
        "max_translation_error_m": 0.5944,
        "max_yaw_error_deg": 11.3023,
    },
}


@dataclass(frozen=True)
class StageMetrics:
    """One stage's row block of the paper's table, plus how much of the flight it covers."""

    rmse_translation_m: float
    rmse_yaw_deg: float
    max_translation_error_m: float
    max_yaw_error_deg: float
    samples: int
    first_estimate_s: float  #: time of the first judged estimate after the reference's start
    rmse_lateral_m: float = float("nan")
    rmse_vertical_m: float = float("nan")

    def table_dict(self) -> dict[str, float]:
        """The four numbers of the paper's table."""
        return {
            k: getattr(self, k)
            for k in (
                "rmse_translation_m",
                "rmse_yaw_deg",
                "max_translation_error_m",
                "max_yaw_error_deg",
            )
        }


@dataclass
class StageErrors:
    """Per-estimate errors of one stage against the reference."""

    t_s: FloatArray
    error_m: FloatArray  #: N x 3, estimate minus reference
    yaw_error_rad: FloatArray  #: signed, wrapped

    def metrics(self, reference_t0_s: float) -> StageMetrics:
        if len(self.t_s) == 0:
            raise ValueError(
                "no estimate of this stage falls within the reference (check time stamps and "
                "frames)"
            )
        norm = np.linalg.norm(self.error_m, axis=1)
        yaw = np.abs(self.yaw_error_rad)
        return StageMetrics(
            rmse_translation_m=float(np.sqrt(np.mean(norm**2))),
            rmse_yaw_deg=float(np.degrees(np.sqrt(np.mean(yaw**2)))),
            max_translation_error_m=float(norm.max()),
            max_yaw_error_deg=float(np.degrees(yaw.max())),
            samples=int(len(self.t_s)),
            first_estimate_s=float(self.t_s[0] - reference_t0_s),
            rmse_lateral_m=float(np.sqrt(np.mean(np.sum(self.error_m[:, :2] ** 2, axis=1)))),
            rmse_vertical_m=float(np.sqrt(np.mean(self.error_m[:, 2] ** 2))),
        )


def _estimate_arrays(
    t_s: ArrayLike, p_map: ArrayLike, yaw_rad: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    t = np.asarray(t_s, np.float64)
    p = np.asarray(p_map, np.float64)
    yaw = np.asarray(yaw_rad, np.float64)
    if t.ndim != 1 or p.shape != (len(t), 3) or yaw.shape != (len(t),):
        raise ValueError(
            f"estimates must be N times, N x 3 positions and N headings, got {t.shape}, {p.shape}, "
            f"{yaw.shape}"
        )
    if not (np.isfinite(t).all() and np.isfinite(p).all() and np.isfinite(yaw).all()):
        raise ValueError("the estimates have NaN or infinite entries")
    if np.any(np.diff(t) < 0):
        k = int(np.argmax(np.diff(t) < 0))
        raise ValueError(
            f"estimate time goes backwards at row {k + 1} ({t[k + 1]:.6f} s after {t[k]:.6f} s)"
        )
    return t, p, yaw


def stage_errors(
    t_s: ArrayLike, p_map: ArrayLike, yaw_rad: ArrayLike, reference: Reference
) -> StageErrors:
    """Errors of estimates (times, N x 3 positions, headings; map frame) against the reference,
    at the estimates that fall where the reference is valid."""
    t, p, yaw = _estimate_arrays(t_s, p_map, yaw_rad)
    valid, dp, dyaw = reference.errors(t, p, yaw)
    return StageErrors(t[valid], dp[valid], dyaw[valid])


def stage_tracks(result) -> dict[str, tuple[FloatArray, FloatArray, FloatArray]]:
    """(times, positions, headings) of each stage of a
    :class:`dronument.localization.pipeline.PipelineResult`:

    - global: the converged MCL estimates (3 Hz while the local refinement holds);
    - local: the accepted scan-bundle ICP results (x, y, yaw), with z from the vertical estimate
      at the same time (the local refinement is both, as in the paper);
    - fused: the Kalman filter's state at IMU rate, from its initialization on.
    """
    g = result.global_track
    converged = g.status == MclStatus.CONVERGED
    out = {"global": (g.t_s[converged], g.p_map[converged], g.yaw_rad[converged])}
    loc, vert = result.local, result.vertical
    ok = loc.status == LocalStatus.OK
    if ok.any() and len(vert):
        z = np.interp(loc.t_s[ok], vert.t_s, vert.z_m)
        out["local"] = (loc.t_s[ok], np.c_[loc.pose[ok, :2], z], loc.pose[ok, 2])
    else:
        out["local"] = (np.zeros(0), np.zeros((0, 3)), np.zeros(0))
    f = result.fused
    live = f.status != FusedStatus.UNINITIALIZED
    out["fused"] = (f.t_s[live], f.p_map[live], f.yaw_rad[live])
    return out


@dataclass
class TrialMetrics:
    """One column of the paper's table, for every stage."""

    name: str
    length_m: float
    duration_s: float
    avg_velocity_mps: float
    max_velocity_mps: float
    stages: dict[str, StageMetrics] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """The metrics.json record: the paper's rows per stage, plus coverage details."""
        return {
            "name": self.name,
            "length_m": self.length_m,
            "duration_s": self.duration_s,
            "avg_velocity_mps": self.avg_velocity_mps,
            "max_velocity_mps": self.max_velocity_mps,
            "stages": {k: asdict(v) for k, v in self.stages.items()},
            **self.extra,
        }


def evaluate_tracks(
    name: str, tracks: dict[str, tuple[ArrayLike, ArrayLike, ArrayLike]], reference: Reference
) -> TrialMetrics:
    """The table column of one trial from each stage's estimates; a stage without any estimate
    within the reference is left out."""
    motion = reference.motion()
    stages = {}
    for stage, (t, p, yaw) in tracks.items():
        errors = stage_errors(t, p, yaw, reference)
        if len(errors.t_s):
            stages[stage] = errors.metrics(reference.t_s[0])
    return TrialMetrics(
        name=name,
        length_m=motion["length_m"],
        duration_s=motion["duration_s"],
        avg_velocity_mps=motion["avg_velocity_mps"],
        max_velocity_mps=motion["max_velocity_mps"],
        stages=stages,
    )


def evaluate_result(name: str, result, reference: Reference) -> TrialMetrics:
    """The table column of one trial from a
    :class:`dronument.localization.pipeline.PipelineResult`."""
    return evaluate_tracks(name, stage_tracks(result), reference)


def nees(errors: ArrayLike, covariance: ArrayLike) -> FloatArray:
    """Normalized estimation error squared e^T P^-1 e per row (N x d errors, N x d x d
    covariances)."""
    e = np.asarray(errors, np.float64)
    P = np.asarray(covariance, np.float64)
    if e.ndim != 2 or P.shape != (len(e), e.shape[1], e.shape[1]):
        raise ValueError(
            f"NEES needs N x d errors and N x d x d covariances, got {e.shape} and {P.shape}"
        )
    return np.einsum("ni,ni->n", e, np.linalg.solve(P, e[..., None])[..., 0])


def fused_nees(result, reference: Reference) -> tuple[FloatArray, FloatArray]:
    """(times, NEES) of the fused state over (x, y, z, yaw), where the reference is valid."""
    f = result.fused
    live = f.status != FusedStatus.UNINITIALIZED
    errors = stage_errors(f.t_s[live], f.p_map[live], f.yaw_rad[live], reference)
    valid, _, _ = reference.at(f.t_s[live])
    P = f.covariance[live][valid]
    return errors.t_s, nees(np.c_[errors.error_m, errors.yaw_error_rad], P)


def local_nees(result, reference: Reference) -> tuple[FloatArray, FloatArray]:
    """(times, NEES) of the accepted ICP results over (x, y, yaw), where the reference is valid."""
    loc = result.local
    ok = loc.status == LocalStatus.OK
    t = loc.t_s[ok]
    valid, dp, dyaw = reference.errors(t, loc.pose[ok, :2], loc.pose[ok, 2])
    e = np.c_[dp, dyaw][valid]
    return t[valid], nees(e, loc.covariance[ok][valid])


def table_markdown(
    trials: list[TrialMetrics], paper: Optional[dict[str, dict[str, float]]] = PAPER_TABLE
) -> str:
    """The paper's table laid out as it is, one column per trial; each stage's rows, and the
    paper's own numbers beside ours (in parentheses) when `paper` has the trial."""
    names = [t.name for t in trials]
    header = "| Trajectory | " + " | ".join(n.replace("trial", "Trial ") for n in names) + " |"
    lines = [header, "|---" + "|---:" * len(trials) + "|"]

    def row(label: str, values: list[str]) -> None:
        lines.append(f"| {label} | " + " | ".join(values) + " |")

    def cell(trial: TrialMetrics, key: str, value: float, digits: int) -> str:
        ref = (paper or {}).get(trial.name, {}).get(key)
        return f"{value:.{digits}f}" + (f" ({ref:.{digits}f})" if ref is not None else "")

    row("length [m]", [cell(t, "length_m", t.length_m, 2) for t in trials])
    row(
        "avg linear velocity [m/s]",
        [cell(t, "avg_velocity_mps", t.avg_velocity_mps, 3) for t in trials],
    )
    row(
        "max linear velocity [m/s]",
        [cell(t, "max_velocity_mps", t.max_velocity_mps, 3) for t in trials],
    )
    labels = {
        "rmse_translation_m": ("RMSE translation [m]", 3),
        "rmse_yaw_deg": ("RMSE absolute orientation [deg]", 2),
        "max_translation_error_m": ("max translation error [m]", 3),
        "max_yaw_error_deg": ("max absolute orientation error [deg]", 2),
    }
    for stage in STAGES:
        if not any(stage in t.stages for t in trials):
            continue
        row(f"**{stage}**", [""] * len(trials))
        for key, (label, digits) in labels.items():
            values = []
            for t in trials:
                if stage not in t.stages:
                    values.append("-")
                    continue
                value = getattr(t.stages[stage], key)
                # The paper reports the fused state: its numbers stand beside our fused rows.
                values.append(
                    cell(t, key, value, digits) if stage == "fused" else f"{value:.{digits}f}"
                )
            row(label, values)
    return "\n".join(lines)


def write_metrics(
    path: PathLike, trials: list[TrialMetrics], realtime_factor: Optional[float], **extra: Any
) -> Path:
    """metrics.json: {"trials": [...], "realtime_factor": ...} plus any `extra` keys (atomically;
    a realtime factor that was not measured is null)."""
    path = Path(path)
    rtf = None if realtime_factor is None else float(realtime_factor)
    payload = {"trials": [t.as_dict() for t in trials], "realtime_factor": rtf, **extra}
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(payload, indent=2))
    tmp.replace(path)
    return path


def read_estimates(path: PathLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(times, positions, headings) from a TUM file or from a CSV of ``dronument localize``
    (columns t_s, x_m, y_m, z_m, yaw_rad; with a status column, only the estimates that count:
    converged MCL rows of a global CSV, initialized rows of a fused CSV)."""
    from dronument.eval.evo import yaw_of

    t, poses = read_estimate_poses(path)
    return t, poses[:, :3, 3], yaw_of(poses)


def read_estimate_poses(path: PathLike) -> tuple[FloatArray, FloatArray]:
    """Times and N x 4 x 4 poses of the estimates in a TUM file (with the file's attitude) or in
    a CSV of ``dronument localize`` (position and heading, roll and pitch zero), the rows that
    count as :func:`read_estimates` selects them."""
    from dronument.eval.evo import poses_of
    from dronument.io.tum import read_tum_poses

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no estimate file at '{path}'")
    if path.suffix.lower() != ".csv":
        return read_tum_poses(path)
    try:
        table = np.genfromtxt(path, delimiter=",", names=True)
    except ValueError as error:
        raise ValueError(f"'{path}' is not an estimate CSV: {error}") from None
    names = table.dtype.names or ()
    missing = [c for c in ("t_s", "x_m", "y_m", "z_m", "yaw_rad") if c not in names]
    if missing:
        raise ValueError(
            f"'{path}' lacks the columns {missing} (expected the CSV of `dronument localize` or a "
            "TUM file)"
        )
    table = np.atleast_1d(table)
    if "status" in names:
        keep = table["status"] == 2 if "particles" in names else table["status"] != 0
        table = table[keep]
    if len(table) == 0:
        raise ValueError(
            f"'{path}' holds no estimate that counts (all rows uninitialized or not converged)"
        )
    p = np.c_[table["x_m"], table["y_m"], table["z_m"]]
    return np.asarray(table["t_s"], np.float64), poses_of(p, np.asarray(table["yaw_rad"]))


def stage_name(path: PathLike) -> str:
    """The stage an estimate file holds, from its name (``..._fused.tum`` -> "fused"), else its
    stem."""
    stem = Path(path).stem
    for stage in STAGES:
        if stem == stage or stem.endswith(("_" + stage, "." + stage, "-" + stage)):
            return stage
    return stem
