# SPDX-License-Identifier: BSD-3-Clause
"""Viewpoints per object and technique. A lattice over the object's surface coordinates, its
spacing the documented extent of one image less the overlap; each node's camera stands off the
surface along its normal at the stand-off distance, or, where that spot is not in the map's
known free space (with clearance) or the gimbal cannot point there, nearer, farther or tilted up
to 25 deg. Elements the lattice leaves undocumented (occluded, out of reach) are filled greedily
with viewpoints that tie into the shots already taken; images that share less than the overlap
(with a margin) with every other image are bridged by one more between them. Planned images
count an element documented only within margins of the request (incidence, sampling distance,
the image's border), so that a shot taken a few centimetres or a degree off its viewpoint still
documents what was planned. Everything is judged on the prepared map, never on the world."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Iterator, Optional

import numpy as np
from numpy.typing import NDArray

from dronument.mission.camera import CameraModel, Requirement, look_angles
from dronument.mission.coverage import MapOcclusion, Observation, observe, pair_overlap
from dronument.mission.free_space import FreeSpace
from dronument.mission.objects import ObjectOfInterest

FloatArray = NDArray[np.float64]

#: The share of an object planned to be documented (the flight must reach 95 %).
PLAN_COVERAGE = 0.99


@dataclass(frozen=True)
class PlanMargins:
    """How much stricter than the request a planned image counts an element documented: the
    incidence this much below the limit, the sampling distance this share of it, the element
    this share of the image's width inside its border; and the overlap planned this much above
    the technique's. A settled shot is within centimetres and a degree or two of its viewpoint."""

    incidence_deg: float = 2.0
    gsd_share: float = 0.97
    border_share: float = 0.02
    overlap: float = 0.1

    def __post_init__(self) -> None:
        if not (0 <= self.incidence_deg < 20 and 0.5 < self.gsd_share <= 1):
            raise ValueError("plan margins: incidence_deg in [0, 20), gsd_share in (0.5, 1]")
        if not (0 <= self.border_share < 0.25 and 0 <= self.overlap < 0.3):
            raise ValueError("plan margins: border_share in [0, 0.25), overlap in [0, 0.3)")


class PlanError(ValueError):
    """A mission the planner refuses before anything flies, with the reason."""


@dataclass
class Viewpoint:
    """One planned shot: the camera's position and pointing (heading, gimbal pitch) and the
    vehicle's centre there, map frame; `documents` the elements of its object it documents
    (on the map)."""

    object_name: str
    p_cam_map: FloatArray
    yaw_rad: float
    pitch_rad: float
    p_body_map: FloatArray
    standoff_m: float
    documents: NDArray[np.bool_]

    def describe(self) -> dict:
        return {
            "object": self.object_name,
            "p_cam_map": self.p_cam_map.round(3).tolist(),
            "p_body_map": self.p_body_map.round(3).tolist(),
            "yaw_deg": round(math.degrees(self.yaw_rad), 2),
            "pitch_deg": round(math.degrees(self.pitch_rad), 2),
            "standoff_m": round(self.standoff_m, 3),
        }


def default_standoff_m(camera: CameraModel, requirement: Requirement) -> float:
    """The requested stand-off, else 3 m or nearer where the sampling distance demands (the
    farthest distance for it at 15 deg incidence, less a fifth)."""
    if requirement.standoff_m is not None:
        return float(requirement.standoff_m)
    return min(3.0, 0.8 * camera.max_distance_m(requirement.gsd_mm_per_px, math.radians(15.0)))


def _tangents(n: FloatArray) -> tuple[FloatArray, FloatArray]:
    helper = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    t1 = np.cross(helper, n)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


class ViewpointPlanner:
    """Viewpoints for objects on one map (see the module's doc)."""

    def __init__(
        self,
        camera: CameraModel,
        free_space: FreeSpace,
        octree: object,
        margins: PlanMargins = PlanMargins(),
    ):
        self.camera = camera
        self.free = free_space
        self.octree = octree
        self.occlusion = MapOcclusion(octree)
        self.margins = margins

    # --- candidates -----------------------------------------------------------------------

    def _candidates(
        self, obj: ObjectOfInterest, k: int, d0: float, d_max: float
    ) -> Iterator[tuple[FloatArray, float, float, FloatArray, float]]:
        """Camera poses for element k in order of preference: along the normal at the stand-off,
        nearer and farther, then tilted 12 and 25 deg four ways."""
        n = obj.n_map[k]
        t1, t2 = _tangents(n)
        distances = [d for d in (d0, 0.8 * d0, 1.2 * d0, 0.6 * d0) if d <= d_max]
        tilts = [(0.0, None)] + [
            (math.radians(a), t) for a in (12.0, 25.0) for t in (t1, -t1, t2, -t2)
        ]
        for tilt, t in tilts:
            w = n if t is None else math.cos(tilt) * n + math.sin(tilt) * t
            for d in distances:
                p_cam = obj.p_map[k] + d * w
                yaw, pitch = look_angles(-w)
                yield p_cam, yaw, pitch, self.camera.body_position(p_cam, yaw), d

    def _feasible(self, p_body: FloatArray, pitch: float) -> bool:
        return bool(self.camera.pitch_ok(pitch)) and bool(self.free.clear(p_body[None])[0])

    def _view(
        self, obj: ObjectOfInterest, req: Requirement, cand: tuple, occluded: bool = True
    ) -> tuple[Viewpoint, Observation]:
        p_cam, yaw, pitch, p_body, d = cand
        m = self.margins
        strict = replace(
            req,
            max_incidence_deg=req.max_incidence_deg - m.incidence_deg,
            gsd_mm_per_px=req.gsd_mm_per_px * m.gsd_share,
        )
        seen = observe(
            self.camera,
            p_cam,
            yaw,
            pitch,
            obj,
            strict,
            self.occlusion if occluded else None,
            border_px=m.border_share * self.camera.width_px,
        )
        return Viewpoint(obj.name, p_cam, yaw, pitch, p_body, d, seen.valid), seen

    # --- checks before planning -----------------------------------------------------------

    def check(self, obj: ObjectOfInterest, req: Requirement) -> None:
        """Refuse (PlanError with the reason) an object the map does not hold or a sampling
        distance no reachable camera position gives."""
        d_max = self.camera.max_distance_m(req.gsd_mm_per_px, 0.0)
        nearest = self.free.clearance_m - float(np.linalg.norm(self.camera.mount_m))
        if d_max < nearest:
            raise PlanError(
                f"object {obj.name!r}: {req.gsd_mm_per_px} mm/px needs the camera within "
                f"{d_max:.2f} m of the surface, but the vehicle keeps its centre "
                f"{self.free.clearance_m} m from it (the camera no nearer than {nearest:.2f} m): "
                "ask for a coarser sampling distance or a longer lens"
            )
        lo, hi = self.octree.bounds()
        inside = ((obj.p_map >= lo) & (obj.p_map <= hi)).all(axis=1)
        values, origin = self.octree.distance_field()
        res = self.octree.resolution_m
        ijk = np.floor((obj.p_map - origin) / res).astype(np.int64)
        nz, ny, nx = values.shape
        inside &= (ijk >= 0).all(axis=1) & (ijk[:, 0] < nx) & (ijk[:, 1] < ny) & (ijk[:, 2] < nz)
        ijk = np.where(inside[:, None], ijk, 0)
        # On a mapped surface: an occupied voxel within 2.5 voxels (a survey leaves holes).
        on = values[ijk[:, 2], ijk[:, 1], ijk[:, 0]] <= 2.5 * res
        share = float((on & inside).mean())
        if share < 0.8:
            raise PlanError(
                f"object {obj.name!r} is not in the map: {share:.0%} of its surface lies on "
                "mapped surfaces (check its coordinates, its normal and the map frame)"
            )

    # --- the lattice ----------------------------------------------------------------------

    def plan(self, obj: ObjectOfInterest, req: Requirement) -> list[Viewpoint]:
        """The viewpoints of one object, in serpentine order over its lattice, or PlanError
        when less than 95 % of it can be documented as asked."""
        self.check(obj, req)
        d_max = self.camera.max_distance_m(req.gsd_mm_per_px, 0.0)
        d0 = min(default_standoff_m(self.camera, req), d_max)
        overlap = req.overlap_fraction
        uv = obj.uv_m
        centre = int(np.argmin(np.linalg.norm(uv - np.median(uv, axis=0), axis=1)))
        first = next(self._candidates(obj, centre, d0, d_max))
        _, nominal = self._view(obj, req, first, occluded=False)
        if not nominal.valid.any():
            raise PlanError(
                f"object {obj.name!r}: no element meets {req.gsd_mm_per_px} mm/px within "
                f"{req.max_incidence_deg} deg from {d0:.2f} m"
            )
        extent = uv[nominal.valid].max(axis=0) - uv[nominal.valid].min(axis=0) + obj.spacing_m
        lo, hi = uv.min(axis=0), uv.max(axis=0) + obj.spacing_m
        axes = []
        for a in range(2):
            span, e = hi[a] - lo[a], max(extent[a], obj.spacing_m)
            # 0.85: an image's documented patch is not a rectangle (incidence, curvature).
            step = max(0.85 * e * (1.0 - overlap), obj.spacing_m)
            count = 1 if span <= e else int(math.ceil((span - e) / step)) + 1
            axes.append(
                np.array([lo[a] + 0.5 * span])
                if count == 1
                else np.linspace(lo[a] + 0.5 * e, hi[a] - 0.5 * e, count)
            )
        views: list[Viewpoint] = []
        for i, u in enumerate(axes[0]):
            column = axes[1] if i % 2 == 0 else axes[1][::-1]
            for v in column:
                k = int(np.argmin(np.linalg.norm(uv - [u, v], axis=1)))
                # The node's patch: what the nominal image documents, moved to the node.
                patch = (np.abs(uv - [u, v]) <= 0.5 * extent + 1e-9).all(axis=1)
                best: Optional[tuple[int, Viewpoint]] = None
                for cand in self._candidates(obj, k, d0, d_max):
                    if not self._feasible(cand[3], cand[2]):
                        continue
                    view, _ = self._view(obj, req, cand)
                    score = int((view.documents & patch).sum())
                    if best is None or score > best[0]:
                        best = (score, view)
                    if score >= 0.8 * patch.sum():
                        break  # good enough: the preferred pose that documents the patch
                if best is not None and best[0] >= 0.3 * patch.sum():
                    views.append(best[1])
        views = self._fill(obj, req, views, d0, d_max, overlap)
        views = self._bridge(obj, req, views, d0, d_max, min(overlap + self.margins.overlap, 0.9))
        covered = np.zeros(len(uv), bool)
        for view in views:
            covered |= view.documents
        share = float(covered.mean())
        if share < 0.95:
            z = obj.p_map[:, 2]
            raise PlanError(
                f"object {obj.name!r} (z {z.min():.1f}-{z.max():.1f} m) is out of reach: only "
                f"{share:.0%} of it can be documented at {req.gsd_mm_per_px} mm/px within "
                f"{req.max_incidence_deg} deg from positions the map knows to be free with "
                f"{self.free.clearance_m} m clearance (too high, enclosed or hidden)"
            )
        return views

    def _fill(
        self,
        obj: ObjectOfInterest,
        req: Requirement,
        views: list[Viewpoint],
        d0: float,
        d_max: float,
        overlap: float,
    ) -> list[Viewpoint]:
        covered = np.zeros(len(obj.uv_m), bool)
        for view in views:
            covered |= view.documents
        for _ in range(20):
            if covered.mean() >= PLAN_COVERAGE:
                break
            missing = np.flatnonzero(~covered)
            picks = missing[np.linspace(0, len(missing) - 1, min(16, len(missing))).astype(int)]
            best: Optional[tuple[float, Viewpoint]] = None
            for k in picks:
                for cand in self._candidates(obj, int(k), d0, d_max):
                    if not self._feasible(cand[3], cand[2]):
                        continue
                    view, _ = self._view(obj, req, cand)
                    docs = view.documents
                    gain = float((docs & ~covered).sum())
                    if gain <= 0:
                        continue
                    # Tied into one other image by the overlap (what photogrammetry matches).
                    tie = max(
                        (float((docs & v.documents).sum()) for v in views), default=0.0
                    ) / max(float(docs.sum()), 1.0)
                    if covered.any() and tie < overlap:
                        continue  # an image that does not tie into the others
                    score = gain * (1.0 if tie >= overlap or not covered.any() else 0.1)
                    if best is None or score > best[0]:
                        best = (score, view)
            if best is None:
                break
            views.append(best[1])
            covered |= best[1].documents
        return views

    def _bridge(
        self,
        obj: ObjectOfInterest,
        req: Requirement,
        views: list[Viewpoint],
        d0: float,
        d_max: float,
        overlap: float,
    ) -> list[Viewpoint]:
        """An image that shares less than `overlap` of what it documents with every other image
        gets a neighbour between it and its best partner: a viewpoint on the elements between
        the two images' documented centres, kept when it raises the weaker image's overlap."""
        if len(views) < 2:
            return views
        for _ in range(2 * len(views)):
            masks = np.array([v.documents for v in views], np.float64)
            shares = pair_overlap([v.documents for v in views])
            weak = [int(i) for i in np.argsort(shares) if shares[i] < overlap]
            added = False
            for i in weak:
                shared = masks @ masks[i]
                shared[i] = -1.0
                j = int(np.argmax(shared))
                centre = 0.5 * (
                    obj.uv_m[views[i].documents].mean(axis=0)
                    + obj.uv_m[views[j].documents].mean(axis=0)
                )
                k = int(np.argmin(np.linalg.norm(obj.uv_m - centre, axis=1)))
                best: Optional[tuple[float, Viewpoint]] = None
                for cand in self._candidates(obj, k, d0, d_max):
                    if not self._feasible(cand[3], cand[2]):
                        continue
                    view, _ = self._view(obj, req, cand)
                    own = float(view.documents.sum())
                    if own <= 0:
                        continue
                    gain = float((view.documents & views[i].documents).sum()) / max(
                        float(views[i].documents.sum()), 1.0
                    )
                    if gain > shares[i] and (best is None or gain > best[0]):
                        best = (gain, view)
                        if gain >= overlap:
                            break
                if best is not None:
                    views.append(best[1])
                    added = True
                    break
            if not added:
                break
        return views


def object_overlap(views: list[Viewpoint]) -> FloatArray:
    """Per viewpoint, the share of what it documents that its best neighbour documents too."""
    return pair_overlap([v.documents for v in views])
