# SPDX-License-Identifier: BSD-3-Clause
"""What one shot documents: the elements of an object in the image, facing the camera, at the
requested sampling distance and incidence, with nothing between. Occlusion comes from the
prepared map for planning (:class:`MapOcclusion`) and from the world's exact geometry for
evaluating a flown mission (:class:`WorldOcclusion`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Protocol

import numpy as np
from numpy.typing import NDArray

from dronument.mission.camera import CameraModel, Requirement, project
from dronument.mission.objects import ObjectOfInterest

FloatArray = NDArray[np.float64]


class Occlusion(Protocol):
    def blocked(self, origin_m: FloatArray, targets_m: FloatArray) -> NDArray[np.bool_]: ...


class MapOcclusion:
    """Lines of sight through the prepared map: blocked when an occupied voxel lies more than
    `margin_m` before the target (the target's own surface voxel is passed)."""

    def __init__(self, octree: Any, margin_m: Optional[float] = None):
        self.octree = octree
        self.margin_m = 2.5 * octree.resolution_m if margin_m is None else float(margin_m)

    def blocked(self, origin_m: FloatArray, targets_m: FloatArray) -> NDArray[np.bool_]:
        if len(targets_m) == 0:
            return np.zeros(0, bool)
        d = targets_m - origin_m
        dist = np.linalg.norm(d, axis=1)
        hits = self.octree.cast_rays(origin_m, d, max_range_m=float(dist.max()) + 0.5)
        return hits.range_m < dist - self.margin_m


class WorldOcclusion:
    """Lines of sight through the world's solids (the truth), map frame in, world frame inside
    (p_world = p_map + shift); glass does not block."""

    def __init__(self, world: Any, origin_shift_m: Any = (0.0, 0.0, 0.0), margin_m: float = 0.02):
        self.world = world
        self.shift = np.asarray(origin_shift_m, np.float64)
        self.margin_m = float(margin_m)

    def blocked(self, origin_m: FloatArray, targets_m: FloatArray) -> NDArray[np.bool_]:
        if len(targets_m) == 0:
            return np.zeros(0, bool)
        d = targets_m - origin_m
        dist = np.linalg.norm(d, axis=1)
        hits = self.world.cast_rays(origin_m + self.shift, d, float(dist.max()) + 0.5)
        return hits.range_m < dist - self.margin_m


@dataclass
class Observation:
    """Per element of one object for one shot: documented (`valid`), its sampling distance
    (mm/px) and incidence (deg); NaN where the element is not in the image."""

    valid: NDArray[np.bool_]
    gsd_mm_per_px: FloatArray
    incidence_deg: FloatArray


def observe(
    camera: CameraModel,
    p_cam_map: FloatArray,
    yaw_rad: float,
    pitch_rad: float,
    obj: ObjectOfInterest,
    requirement: Requirement,
    occlusion: Optional[Occlusion],
    border_px: float = 0.0,
) -> Observation:
    """The elements of `obj` one shot documents (see the module's doc)."""
    u, v, depth = project(camera, p_cam_map, yaw_rad, pitch_rad, obj.p_map)
    in_image = (
        (depth > 0.05)
        & (u >= border_px)
        & (u <= camera.width_px - border_px)
        & (v >= border_px)
        & (v <= camera.height_px - border_px)
    )
    to_cam = p_cam_map - obj.p_map
    dist = np.linalg.norm(to_cam, axis=1)
    cos_inc = np.einsum("ij,ij->i", to_cam, obj.n_map) / np.maximum(dist, 1e-9)
    incidence = np.degrees(np.arccos(np.clip(cos_inc, -1.0, 1.0)))
    with np.errstate(divide="ignore", invalid="ignore"):
        gsd = camera.gsd_mm_per_px(dist, np.radians(np.minimum(incidence, 89.9)))
    ok = (
        in_image
        & (cos_inc > 0)
        & (incidence <= requirement.max_incidence_deg + 1e-9)
        & (gsd <= requirement.gsd_mm_per_px + 1e-9)
    )
    if occlusion is not None and ok.any():
        idx = np.flatnonzero(ok)
        ok[idx[occlusion.blocked(np.asarray(p_cam_map, np.float64), obj.p_map[idx])]] = False
    gsd = np.where(in_image, gsd, np.nan)
    incidence = np.where(in_image, incidence, np.nan)
    return Observation(ok, gsd, incidence)


def pair_overlap(masks: list[NDArray[np.bool_]]) -> FloatArray:
    """Per shot of one object, the share of its documented elements that its best neighbouring
    shot documents too (1 for a lone shot of an object covered by one image: nothing to tie)."""
    if len(masks) <= 1:
        return np.ones(len(masks))
    m = np.asarray(masks, np.float64)
    shared = m @ m.T
    own = np.diag(shared).copy()
    np.fill_diagonal(shared, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = shared.max(axis=1) / own
    return np.where(own > 0, share, 0.0)
