# SPDX-License-Identifier: BSD-3-Clause
"""The restorer's record of a flown mission and its evaluation.

Every shot is listed with its camera pose in the map (as the vehicle estimated it), object,
technique, sampling distance, incidence and light, and rendered from the world's geometry lit by
the onboard light along the optical axis, so a person can look at what the camera saw. The
evaluation measures each object's coverage from the cameras' true poses against the world's
exact geometry (the truth, never the map): an element counts when a shot saw it unoccluded, in
the image, at the requested sampling distance and incidence."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from dronument.mission.camera import CameraModel, camera_axes
from dronument.mission.coverage import WorldOcclusion, observe, pair_overlap
from dronument.mission.navigator import MissionRun, Shot
from dronument.mission.objects import ObjectOfInterest

FloatArray = NDArray[np.float64]


def _object_truth(run: MissionRun, world: Any, shift: FloatArray) -> dict[str, dict[str, Any]]:
    plan = run.plan
    occlusion = WorldOcclusion(world, shift)
    out: dict[str, dict[str, Any]] = {}
    for name, obj in plan.objects.items():
        req = plan.requirements[name]
        shots = [s for s in run.shots if s.viewpoint.object_name == name]
        masks, gsd, inc = [], [], []
        for s in shots:
            seen = observe(
                plan.camera, s.p_cam_true_map, s.yaw_true_rad, s.pitch_rad, obj, req, occlusion
            )
            masks.append(seen.valid)
            gsd.append(np.where(seen.valid, seen.gsd_mm_per_px, np.inf))
            inc.append(np.where(seen.valid, seen.incidence_deg, np.inf))
        n = len(obj.p_map)
        count = np.sum(masks, axis=0) if masks else np.zeros(n, int)
        covered = count > 0
        best_gsd = np.min(gsd, axis=0) if gsd else np.full(n, np.inf)
        best_inc = np.min(inc, axis=0) if inc else np.full(n, np.inf)
        overlap = pair_overlap(masks) if masks else np.zeros(0)
        out[name] = {
            "name": name,
            "technique": req.technique.label,
            "coverage": float(covered.mean()),
            "gsd_mm_per_px": float(best_gsd[covered].max()) if covered.any() else None,
            "max_incidence_deg": float(best_inc[covered].max()) if covered.any() else None,
            "shots": len(shots),
            "overlap_min": float(overlap.min()) if len(overlap) > 1 else None,
            "overlap_required": req.overlap_fraction,
            "requested_gsd_mm_per_px": req.gsd_mm_per_px,
            "requested_max_incidence_deg": req.max_incidence_deg,
            "_count": count,
            "_masks": masks,
        }
    return out


def coverage_counts(
    run: MissionRun, world: Any, origin_shift_m: Any = (0.0, 0.0, 0.0)
) -> dict[str, NDArray[np.int64]]:
    """Per object, how many shots documented each element as asked (the world's truth)."""
    truth = _object_truth(run, world, np.asarray(origin_shift_m, np.float64))
    return {name: t["_count"] for name, t in truth.items()}


def evaluate(run: MissionRun, world: Any, origin_shift_m: Any = (0.0, 0.0, 0.0)) -> dict[str, Any]:
    """The mission's figures (``mission.json``): per object coverage, worst sampling distance
    and incidence of its documented elements, shots and overlap; collisions, entries into space
    the camera had not seen free, planning and flight time beside the tour's lower bound."""
    shift = np.asarray(origin_shift_m, np.float64)
    truth = _object_truth(run, world, shift)
    events = [e["event"] for e in run.events]
    return {
        "objects": [{k: v for k, v in o.items() if not k.startswith("_")} for o in truth.values()],
        "collisions": int(run.collided),
        "unseen_space_entries": int(run.unseen_entries),
        "planning_s": round(run.plan.planning_s, 3),
        "flight_s": round(run.flight_s, 2),
        "lower_bound_s": round(run.plan.lower_bound_s, 2),
        "tour_length_m": round(run.plan.tour_length_m, 2),
        "shots": len(run.shots),
        "planned_shots": run.plan.shot_count,
        "skipped": list(run.skipped),
        "aborted": run.aborted,
        "landed": run.landed,
        "sorties": len(run.results),
        "cuts": events.count("cut"),
        "repairs": events.count("repair"),
        "seed": run.seed,
        "wall_s": round(run.seconds, 2),
        "fused_rmse_m": round(run.fused_rmse_m, 4),
    }


def shot_records(
    run: MissionRun, world: Any, origin_shift_m: Any = (0.0, 0.0, 0.0)
) -> list[dict[str, Any]]:
    """One entry per shot: pose in the map (estimated), object, technique, sampling distance and
    incidence (median over what it documented), light."""
    plan = run.plan
    shift = np.asarray(origin_shift_m, np.float64)
    occlusion = WorldOcclusion(world, shift)
    rows = []
    for k, s in enumerate(run.shots):
        obj = plan.objects[s.viewpoint.object_name]
        req = plan.requirements[obj.name]
        seen = observe(
            plan.camera, s.p_cam_true_map, s.yaw_true_rad, s.pitch_rad, obj, req, occlusion
        )
        v = seen.valid
        rows.append(
            {
                "index": k,
                "t_s": round(s.t_s, 3),
                "object": obj.name,
                "technique": s.technique,
                "p_cam_map": np.round(s.p_cam_est_map, 4).tolist(),
                "yaw_deg": round(math.degrees(s.yaw_est_rad), 3),
                "gimbal_pitch_deg": round(math.degrees(s.pitch_rad), 3),
                "gsd_mm_per_px": round(float(np.median(seen.gsd_mm_per_px[v])), 4)
                if v.any()
                else None,
                "incidence_deg": round(float(np.median(seen.incidence_deg[v])), 2)
                if v.any()
                else None,
                "documents_share": round(float(v.mean()), 4),
                "settled": bool(s.settled),
                "light": {
                    "on": True,
                    "flux_lm": plan.camera.light.flux_lm,
                    "beam_deg": plan.camera.light.beam_deg,
                    "collinear": True,
                },
                "image": f"shots/{k:03d}.png",
            }
        )
    return rows


def render_view(
    world: Any,
    camera: CameraModel,
    p_cam_map: FloatArray,
    yaw_rad: float,
    pitch_rad: float,
    objects: Sequence[ObjectOfInterest] = (),
    origin_shift_m: Any = (0.0, 0.0, 0.0),
    width: int = 240,
) -> FloatArray:
    """A grey image (rows x columns in [0, 1]) of what the camera sees: the world's surfaces lit
    by the onboard light along the optical axis (falling off with the square of the distance and
    the beam's profile, Lambert's cosine), objects of interest painted with a pattern."""
    height = max(int(round(width * camera.height_px / camera.width_px)), 1)
    forward, right, down = camera_axes(yaw_rad, pitch_rad)
    fx = camera.focal_mm / camera.pixel_mm * width / camera.width_px
    u = (np.arange(width) + 0.5 - 0.5 * width) / fx
    v = (np.arange(height) + 0.5 - 0.5 * height) / fx
    uu, vv = np.meshgrid(u, v)
    dirs = forward + uu[..., None] * right + vv[..., None] * down
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    shift = np.asarray(origin_shift_m, np.float64)
    hits = world.cast_rays(np.asarray(p_cam_map) + shift, dirs.reshape(-1, 3), 60.0)
    r = hits.range_m.reshape(height, width)
    pts = np.asarray(p_cam_map) + dirs * np.where(np.isfinite(r), r, np.nan)[..., None]
    gy, gx = np.gradient(pts, axis=(0, 1))
    n = np.cross(gx, gy)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    cos_inc = np.abs(np.einsum("ijk,ijk->ij", n, -dirs))
    off_axis = np.degrees(np.arccos(np.clip(dirs @ forward, -1, 1)))
    beam = np.exp(-4.0 * math.log(2.0) * (off_axis / camera.light.beam_deg) ** 2)
    albedo = np.full(r.shape, 0.55)
    flat = pts.reshape(-1, 3)
    valid = np.isfinite(flat).all(axis=1)
    for obj in objects:
        lo, hi = obj.p_map.min(axis=0) - 0.1, obj.p_map.max(axis=0) + 0.1
        near = valid & (flat >= lo).all(axis=1) & (flat <= hi).all(axis=1)
        if not near.any():
            continue
        from scipy.spatial import cKDTree

        d, idx = cKDTree(obj.p_map).query(flat[near], distance_upper_bound=2 * obj.spacing_m)
        on = np.isfinite(d)
        uv = obj.uv_m[np.minimum(idx, len(obj.uv_m) - 1)]
        pattern = (
            0.55
            + 0.3 * np.sin(6.0 * uv[:, 0]) * np.cos(5.0 * uv[:, 1])
            + 0.1 * np.sin(23.0 * (uv[:, 0] + uv[:, 1]))
        )
        a = albedo.reshape(-1)
        sel = np.flatnonzero(near)[on]
        a[sel] = np.clip(pattern[on], 0.05, 0.95)
    light = albedo * beam * cos_inc / np.maximum(r, 0.3) ** 2
    light = np.where(np.isfinite(light), light, 0.0)
    scale = np.percentile(light[light > 0], 99) if (light > 0).any() else 1.0
    return np.clip(light / max(scale, 1e-12), 0.0, 1.0) ** (1 / 2.2)


def write_record(
    output: Path,
    run: MissionRun,
    world: Any,
    origin_shift_m: Any = (0.0, 0.0, 0.0),
    render: bool = True,
    figures: bool = True,
) -> dict[str, Any]:
    """DIR/mission.json (the figures), DIR/shots.json (the restorer's list), DIR/shots/NNN.png
    (rendered views), DIR/contact_sheet.png, DIR/plan.png and DIR/coverage.png."""
    output = Path(output)
    output.mkdir(parents=True, exist_ok=True)
    summary = evaluate(run, world, origin_shift_m)
    rows = shot_records(run, world, origin_shift_m)
    images = []
    if render:
        import matplotlib.pyplot as plt

        (output / "shots").mkdir(exist_ok=True)
        objects = list(run.plan.objects.values())
        for row, shot in zip(rows, run.shots):
            image = render_view(
                world,
                run.plan.camera,
                shot.p_cam_true_map,
                shot.yaw_true_rad,
                shot.pitch_rad,
                objects,
                origin_shift_m,
            )
            plt.imsave(output / row["image"], image, cmap="gray", vmin=0, vmax=1)
            images.append(image)
    _write_json(output / "mission.json", summary)
    _write_json(
        output / "shots.json", {"shots": rows, "events": run.events, "plan": run.plan.summary()}
    )
    if figures:
        from dronument.mission.plots import contact_sheet, coverage_figure, plan_figure

        plan_figure(run.plan, run.p_true_map).savefig(output / "plan.png", dpi=110)
        truth = _object_truth(run, world, np.asarray(origin_shift_m, np.float64))
        coverage_figure(run.plan, {k: v["_count"] for k, v in truth.items()}).savefig(
            output / "coverage.png", dpi=110
        )
        if images:
            contact_sheet(images, rows).savefig(output / "contact_sheet.png", dpi=110)
        import matplotlib.pyplot as plt

        plt.close("all")
    return summary


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value)} to JSON")


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=_json_default) + "\n")
    tmp.replace(path)


def load_summary(path: Path) -> Optional[dict[str, Any]]:
    p = Path(path)
    return json.loads(p.read_text()) if p.is_file() else None


__all__ = ["coverage_counts", "evaluate", "render_view", "shot_records", "write_record", "Shot"]
