# SPDX-License-Identifier: BSD-3-Clause
"""The documentation camera: a photographic camera on a 2-axis stabilized gimbal (pitch and
roll; the heading is the vehicle's), with an onboard light collinear with its optical axis, and
the techniques a restorer asks of it with their requirements (ground sampling distance,
incidence, overlap)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Optional

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument.core.enums import LabelledEnum

FloatArray = NDArray[np.float64]


class Technique(LabelledEnum):
    """How an object is documented."""

    DIRECT_LIGHTING = 0  #: single shots lit by the onboard light along the optical axis
    PHOTOGRAMMETRY = 1  #: overlapping shots for an orthophoto / textured model
    RECONSTRUCTION = 2  #: dense overlap for 3-D reconstruction


#: Overlap of neighbouring images each technique needs by default (share of an image's area).
DEFAULT_OVERLAP = {
    Technique.DIRECT_LIGHTING: 0.2,
    Technique.PHOTOGRAMMETRY: 0.6,
    Technique.RECONSTRUCTION: 0.7,
}


@dataclass(frozen=True)
class Requirement:
    """What a restorer asks for an object: the technique, the ground sampling distance (mm per
    pixel, at most), the incidence of the line of sight on the surface (at most) and the overlap
    of neighbouring images (the technique's default when None). `standoff_m`: the camera's
    distance from the surface (None: chosen from the sampling distance, at most 3 m)."""

    technique: Technique = Technique.PHOTOGRAMMETRY
    gsd_mm_per_px: float = 1.0
    max_incidence_deg: float = 30.0
    overlap: Optional[float] = None
    standoff_m: Optional[float] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "technique", Technique.parse(self.technique))
        if not (math.isfinite(self.gsd_mm_per_px) and self.gsd_mm_per_px > 0):
            raise ValueError(f"gsd_mm_per_px must be positive, got {self.gsd_mm_per_px}")
        if not 0 < self.max_incidence_deg < 90:
            raise ValueError(
                f"max_incidence_deg must lie in (0, 90) deg, got {self.max_incidence_deg}"
            )
        if self.overlap is not None and not 0 <= self.overlap < 0.95:
            raise ValueError(f"overlap must lie in [0, 0.95), got {self.overlap}")
        if self.standoff_m is not None and not (
            math.isfinite(self.standoff_m) and self.standoff_m > 0
        ):
            raise ValueError(f"standoff_m must be positive, got {self.standoff_m}")

    @property
    def overlap_fraction(self) -> float:
        return DEFAULT_OVERLAP[self.technique] if self.overlap is None else float(self.overlap)

    def to_dict(self) -> dict[str, Any]:
        return {
            "technique": self.technique.label,
            "gsd_mm_per_px": self.gsd_mm_per_px,
            "max_incidence_deg": self.max_incidence_deg,
            "overlap": self.overlap_fraction,
            "standoff_m": self.standoff_m,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Requirement":
        known = {"technique", "gsd_mm_per_px", "max_incidence_deg", "overlap", "standoff_m"}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown requirement keys {sorted(unknown)}; known: {sorted(known)}")
        return cls(**data)


@dataclass(frozen=True)
class Light:
    """The onboard light, collinear with the optical axis: luminous flux and beam angle (full
    width at half maximum)."""

    flux_lm: float = 6000.0
    beam_deg: float = 60.0


@dataclass(frozen=True)
class CameraModel:
    """A photographic camera (default: 24 MP APS-C sensor behind a 24 mm lens, 52 x 36 deg) on a
    gimbal that stabilizes roll and sets the pitch within limits (+ up); the heading is the
    vehicle's. `mount_m`: the optical centre in the heading-aligned body frame (x forward, z up).
    """

    width_px: int = 6000
    height_px: int = 4000
    sensor_width_mm: float = 23.5
    sensor_height_mm: float = 15.6
    focal_mm: float = 24.0
    pitch_min_deg: float = -90.0
    pitch_max_deg: float = 90.0
    roll_limit_deg: float = 30.0
    mount_m: tuple[float, float, float] = (0.2, 0.0, 0.1)
    light: Light = field(default_factory=Light)

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px", "sensor_width_mm", "sensor_height_mm", "focal_mm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"CameraModel.{name} must be positive, got {value}")
        if not -90.0 <= self.pitch_min_deg < self.pitch_max_deg <= 90.0:
            raise ValueError("the gimbal's pitch limits must satisfy -90 <= min < max <= 90 deg")

    @property
    def pixel_mm(self) -> float:
        return self.sensor_width_mm / self.width_px

    @property
    def hfov_rad(self) -> float:
        return 2.0 * math.atan(0.5 * self.sensor_width_mm / self.focal_mm)

    @property
    def vfov_rad(self) -> float:
        return 2.0 * math.atan(0.5 * self.sensor_height_mm / self.focal_mm)

    def gsd_mm_per_px(self, distance_m: ArrayLike, incidence_rad: ArrayLike = 0.0) -> FloatArray:
        """Ground sampling distance on a surface at `distance_m` seen at `incidence_rad` from its
        normal (the coarser direction: the footprint stretches by 1 / cos(incidence))."""
        d = np.asarray(distance_m, np.float64)
        return d * 1000.0 * self.pixel_mm / self.focal_mm / np.cos(incidence_rad)

    def max_distance_m(self, gsd_mm_per_px: float, incidence_rad: float = 0.0) -> float:
        """The farthest the camera may be for `gsd_mm_per_px` at that incidence."""
        return gsd_mm_per_px * math.cos(incidence_rad) * self.focal_mm / (1000.0 * self.pixel_mm)

    def footprint_m(self, distance_m: float) -> tuple[float, float]:
        """Width and height of the image on a plane facing the camera at `distance_m`."""
        return (
            distance_m * self.sensor_width_mm / self.focal_mm,
            distance_m * self.sensor_height_mm / self.focal_mm,
        )

    def pitch_ok(self, pitch_rad: ArrayLike) -> NDArray[np.bool_]:
        p = np.degrees(np.asarray(pitch_rad, np.float64))
        return (p >= self.pitch_min_deg - 1e-9) & (p <= self.pitch_max_deg + 1e-9)

    def body_position(self, p_cam_map: ArrayLike, yaw_rad: float) -> FloatArray:
        """Where the vehicle's centre is when its camera is at `p_cam_map` at heading `yaw_rad`."""
        return np.asarray(p_cam_map, np.float64) - _yaw_matrix(yaw_rad) @ np.asarray(self.mount_m)

    def camera_position(self, p_body_map: ArrayLike, yaw_rad: float) -> FloatArray:
        return np.asarray(p_body_map, np.float64) + _yaw_matrix(yaw_rad) @ np.asarray(self.mount_m)

    def with_(self, **changes: Any) -> "CameraModel":
        return replace(self, **changes)


def _yaw_matrix(yaw_rad: float) -> FloatArray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def camera_axes(yaw_rad: float, pitch_rad: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The optical axis (forward), image right and image down, map frame, for a level-held
    camera at heading `yaw_rad` tilted by `pitch_rad` (+ up)."""
    cy, sy, cp, sp = math.cos(yaw_rad), math.sin(yaw_rad), math.cos(pitch_rad), math.sin(pitch_rad)
    forward = np.array([cp * cy, cp * sy, sp])
    right = np.array([sy, -cy, 0.0])
    down = np.cross(forward, right)
    return forward, right, down


def look_angles(direction: ArrayLike, yaw_hint_rad: float = 0.0) -> tuple[float, float]:
    """Heading and gimbal pitch that point the optical axis along `direction`; a vertical
    direction keeps `yaw_hint_rad`."""
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    horizontal = math.hypot(d[0], d[1])
    yaw = math.atan2(d[1], d[0]) if horizontal > 1e-6 else float(yaw_hint_rad)
    return yaw, math.atan2(d[2], horizontal)


def project(
    camera: CameraModel, p_cam_map: FloatArray, yaw_rad: float, pitch_rad: float, p_map: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Pixel coordinates (u right, v down, from the top-left corner) and depth along the optical
    axis of the points `p_map`; depth <= 0 behind the camera."""
    forward, right, down = camera_axes(yaw_rad, pitch_rad)
    d = p_map - p_cam_map
    depth = d @ forward
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = camera.focal_mm / camera.pixel_mm / depth
        u = 0.5 * camera.width_px + (d @ right) * scale
        v = 0.5 * camera.height_px + (d @ down) * scale
    return u, v, depth
