# SPDX-License-Identifier: BSD-3-Clause
"""Objects of interest: surface patches in the map frame (a fresco on a vault, a retable, a
pillar capital, a statue), each sampled into small surface elements with their normals and
surface coordinates, so coverage, sampling distance and incidence are measured per element.
:func:`church_objects` names the default set of the procedural church."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class ObjectOfInterest:
    """A surface patch: `p_map` N x 3 element centres with unit outward `n_map` (towards where
    the camera may stand), `uv_m` N x 2 surface coordinates (metres along the surface), each
    element of area `area_m2` / N; `outline_map` a closed polyline for plots; `kind` names the
    shape ('plane', 'cylinder')."""

    name: str
    kind: str
    p_map: FloatArray
    n_map: FloatArray
    uv_m: FloatArray
    area_m2: float
    outline_map: FloatArray
    spacing_m: float

    def __post_init__(self) -> None:
        n = len(self.p_map)
        if not self.name:
            raise ValueError("an object of interest needs a name")
        if n == 0:
            raise ValueError(f"object {self.name!r} has no surface")
        for key, cols in (("p_map", 3), ("n_map", 3), ("uv_m", 2)):
            a = getattr(self, key)
            if a.shape != (n, cols) or not np.isfinite(a).all():
                raise ValueError(f"object {self.name!r}: {key} must be finite {n} x {cols}")

    @property
    def centre_map(self) -> FloatArray:
        return self.p_map.mean(axis=0)

    @property
    def size_m(self) -> tuple[float, float]:
        span = self.uv_m.max(axis=0) - self.uv_m.min(axis=0)
        return float(span[0]) + self.spacing_m, float(span[1]) + self.spacing_m

    def shifted(self, offset_m: ArrayLike) -> "ObjectOfInterest":
        o = np.asarray(offset_m, np.float64)
        return ObjectOfInterest(
            self.name,
            self.kind,
            self.p_map + o,
            self.n_map,
            self.uv_m,
            self.area_m2,
            self.outline_map + o,
            self.spacing_m,
        )

    def describe(self) -> dict[str, Any]:
        w, h = self.size_m
        return {
            "name": self.name,
            "kind": self.kind,
            "centre_map": self.centre_map.round(3).tolist(),
            "size_m": [round(w, 3), round(h, 3)],
            "area_m2": round(self.area_m2, 3),
            "elements": len(self.p_map),
        }


def _unit(v: ArrayLike, name: str) -> FloatArray:
    a = np.asarray(v, np.float64).reshape(-1)
    if a.shape != (3,) or not np.isfinite(a).all() or np.linalg.norm(a) < 1e-9:
        raise ValueError(f"{name} must be a non-zero 3-vector, got {v!r}")
    return a / np.linalg.norm(a)


def _point(v: ArrayLike, name: str) -> FloatArray:
    a = np.asarray(v, np.float64).reshape(-1)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise ValueError(f"{name} must be 3 finite coordinates (m), got {v!r}")
    return a


def _positive(x: float, name: str) -> float:
    if not (math.isfinite(x) and x > 0):
        raise ValueError(f"{name} must be positive, got {x}")
    return float(x)


def _grid(extent_u: float, extent_v: float, spacing: float) -> tuple[FloatArray, FloatArray]:
    nu, nv = max(int(round(extent_u / spacing)), 1), max(int(round(extent_v / spacing)), 1)
    u = (np.arange(nu) + 0.5) * (extent_u / nu)
    v = (np.arange(nv) + 0.5) * (extent_v / nv)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    return uu.ravel(), vv.ravel()


def planar(
    name: str,
    centre_map: ArrayLike,
    normal: ArrayLike,
    width_m: float,
    height_m: float,
    up: ArrayLike = (0.0, 0.0, 1.0),
    spacing_m: float = 0.05,
) -> ObjectOfInterest:
    """A flat rectangle facing along `normal`, `width_m` across and `height_m` along `up`
    (projected onto the plane; for a ceiling, +x is taken as up)."""
    c, n = _point(centre_map, "centre_map"), _unit(normal, "normal")
    w, h, s = (
        _positive(width_m, "width_m"),
        _positive(height_m, "height_m"),
        _positive(spacing_m, "spacing_m"),
    )
    up_v = _unit(up, "up")
    up_v = up_v - (up_v @ n) * n
    if np.linalg.norm(up_v) < 1e-6:
        up_v = np.array([1.0, 0.0, 0.0]) - n[0] * n
    up_v /= np.linalg.norm(up_v)
    right = np.cross(up_v, n)
    u, v = _grid(w, h, s)
    p = c + (u - 0.5 * w)[:, None] * right + (v - 0.5 * h)[:, None] * up_v
    corners = [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5), (-0.5, -0.5)]
    outline = np.array([c + a * w * right + b * h * up_v for a, b in corners])
    return ObjectOfInterest(
        name, "plane", p, np.repeat(n[None], len(p), axis=0), np.c_[u, v], w * h, outline, s
    )


def cylindrical(
    name: str,
    axis_point_map: ArrayLike,
    axis: ArrayLike,
    radius_m: float,
    span_m: tuple[float, float],
    angles_deg: tuple[float, float],
    reference: ArrayLike,
    inward: bool = False,
    spacing_m: float = 0.05,
) -> ObjectOfInterest:
    """A patch of a circular cylinder: around `axis` through `axis_point_map`, `span_m` along
    the axis, `angles_deg` measured from `reference` (perpendicular to the axis) turning right
    handed about the axis. Outward normals for a pillar or statue, `inward` for a vault seen
    from inside."""
    c, a = _point(axis_point_map, "axis_point_map"), _unit(axis, "axis")
    r, s = _positive(radius_m, "radius_m"), _positive(spacing_m, "spacing_m")
    e1 = _unit(reference, "reference")
    e1 = e1 - (e1 @ a) * a
    if np.linalg.norm(e1) < 1e-6:
        raise ValueError("reference must not be parallel to the axis")
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(a, e1)
    lo, hi = float(span_m[0]), float(span_m[1])
    phi0, phi1 = math.radians(angles_deg[0]), math.radians(angles_deg[1])
    if not (hi > lo and phi1 > phi0 and phi1 - phi0 <= 2 * math.pi):
        raise ValueError(f"object {name!r}: span and angles must be increasing ranges")
    u, v = _grid(hi - lo, r * (phi1 - phi0), s)
    phi = phi0 + v / r
    radial = np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2
    p = c + (lo + u)[:, None] * a + r * radial
    normal = -radial if inward else radial
    ring = np.linspace(phi0, phi1, 24)
    rim = lambda z: [c + z * a + r * (math.cos(t) * e1 + math.sin(t) * e2) for t in ring]  # noqa: E731
    outline = np.array(rim(lo) + rim(hi)[::-1] + [rim(lo)[0]])
    area = (hi - lo) * r * (phi1 - phi0)
    return ObjectOfInterest(name, "cylinder", p, normal, np.c_[u, v], area, outline, s)


def _bounds(world: Any, label: str) -> list[tuple[FloatArray, FloatArray]]:
    return [
        (np.asarray(b[0]), np.asarray(b[1]))
        for b in (p.bounds() for p in world.primitives if p.label == label)
    ]


def church_objects(
    world: Any,
    origin_shift_m: ArrayLike = (0.0, 0.0, 0.0),
    nave_height_m: float = 10.0,
    nave_width_m: float = 10.0,
    names: Optional[Sequence[str]] = None,
) -> list[ObjectOfInterest]:
    """The procedural church's default objects of interest, in the map frame (world frame less
    `origin_shift_m`): three vault frescoes 12-15 m up, the retable's painted panel above the
    altar table, the organ front, four pillar capitals facing the nave, the pulpit's basket
    and every statue's face towards the nave (100 deg of it). `names` keeps only those (in that
    order)."""
    shift = np.asarray(origin_shift_m, np.float64)
    half = 0.5 * nave_width_m
    axis_c = np.array([0.0, 0.0, nave_height_m])
    out: list[ObjectOfInterest] = []
    # Frescoes on the inside of the barrel vault (radius = half the span, axis along x).
    for name, (x0, x1), angles in (
        ("vault fresco west", (4.0, 8.0), (-30.0, 30.0)),
        ("vault fresco centre", (13.0, 17.0), (-30.0, 30.0)),
        ("vault fresco east lunette", (22.5, 26.0), (25.0, 65.0)),
    ):
        out.append(
            cylindrical(name, axis_c, (1, 0, 0), half, (x0, x1), angles, (0, 0, 1), inward=True)
        )
    for lo, hi in _bounds(world, "retable"):
        z0 = lo[2] + 1.05  # above the altar table
        out.append(
            planar(
                "retable",
                [lo[0], 0.5 * (lo[1] + hi[1]), 0.5 * (z0 + hi[2])],
                (-1, 0, 0),
                hi[1] - lo[1],
                hi[2] - z0,
            )
        )
    for lo, hi in _bounds(world, "organ"):
        z0 = lo[2] + 0.8  # the pipes above the console
        out.append(
            planar(
                "organ",
                [hi[0], 0.5 * (lo[1] + hi[1]), 0.5 * (z0 + hi[2])],
                (1, 0, 0),
                hi[1] - lo[1],
                hi[2] - z0,
            )
        )
    pillars = sorted(_bounds(world, "pillar"), key=lambda b: (b[0][0], b[0][1]))
    picks = [(10.0, 1.0), (15.0, 1.0), (15.0, -1.0), (20.0, -1.0)]
    for x_want, side in picks:
        cands = [b for b in pillars if np.sign(0.5 * (b[0][1] + b[1][1])) == side]
        if not cands:
            continue
        lo, hi = min(cands, key=lambda b: abs(0.5 * (b[0][0] + b[1][0]) - x_want))
        centre = 0.5 * (lo + hi)
        r = 0.5 * (hi[0] - lo[0])
        facing = -side * 90.0  # towards the nave
        tag = "north" if side > 0 else "south"
        out.append(
            cylindrical(
                f"capital {tag} x{centre[0]:.0f}",
                [centre[0], centre[1], 0.0],
                (0, 0, 1),
                r,
                (hi[2] - 0.7, hi[2]),
                (facing - 75.0, facing + 75.0),
                (1, 0, 0),
            )
        )
    # The pulpit's basket (the upper, wider cylinder), its face towards the nave's centre line.
    baskets = [b for b in _bounds(world, "pulpit") if b[1][0] - b[0][0] > 0.6]
    for lo, hi in baskets[:1]:
        centre = 0.5 * (lo + hi)
        facing = -float(np.sign(centre[1]) or 1.0) * 90.0
        out.append(
            cylindrical(
                "pulpit",
                [centre[0], centre[1], 0.0],
                (0, 0, 1),
                0.5 * (hi[0] - lo[0]),
                (lo[2], hi[2]),
                (facing - 60.0, facing + 60.0),
                (1, 0, 0),
            )
        )
    for k, (lo, hi) in enumerate(sorted(_bounds(world, "statue"), key=lambda b: b[0][0])):
        centre = 0.5 * (lo + hi)
        r = 0.5 * (hi[0] - lo[0])
        side = float(np.sign(centre[1])) or 1.0
        facing = -side * 90.0
        out.append(
            cylindrical(
                f"statue {k + 1}",
                [centre[0], centre[1], 0.0],
                (0, 0, 1),
                r,
                (lo[2], hi[2]),
                (facing - 50.0, facing + 50.0),
                (1, 0, 0),
            )
        )
    out = [o.shifted(-shift) for o in out]
    if names is not None:
        by_name = {o.name: o for o in out}
        missing = [n for n in names if n not in by_name]
        if missing:
            raise ValueError(f"the church has no objects {missing}; it has {sorted(by_name)}")
        out = [by_name[n] for n in names]
    return out


def pick_planar(
    octree: Any,
    name: str,
    point_map: ArrayLike,
    width_m: float,
    height_m: float,
    up: ArrayLike = (0.0, 0.0, 1.0),
    spacing_m: float = 0.05,
    radius_m: float = 0.4,
) -> ObjectOfInterest:
    """A flat patch picked from the map: centred on the mapped surface nearest `point_map`
    (within `radius_m`), its normal the least-variance direction of the occupied voxels there,
    turned towards the side the map knows to be free."""
    p = _point(point_map, "point_map")
    res = float(octree.resolution_m)
    offsets = np.arange(-radius_m, radius_m + 1e-9, res)
    grid = np.stack(np.meshgrid(offsets, offsets, offsets, indexing="ij"), -1).reshape(-1, 3)
    grid = grid[np.linalg.norm(grid, axis=1) <= radius_m] + p
    occupied = grid[np.asarray(octree.occupancy(grid)) == 1]
    if len(occupied) < 6:
        raise ValueError(
            f"{name!r}: the map has no surface within {radius_m} m of {p.round(2).tolist()}"
        )
    centre = occupied.mean(axis=0)
    _, _, vt = np.linalg.svd(occupied - centre)
    normal = vt[2]
    ahead = np.asarray(octree.occupancy(np.array([centre + 0.3 * normal, centre - 0.3 * normal])))
    if ahead[0] != 0 and ahead[1] == 0:
        normal = -normal
    elif ahead[0] != 0:
        raise ValueError(f"{name!r}: neither side of the surface at {centre.round(2)} is free")
    # The patch lies on the surface: the voxels' centres are half a voxel behind it.
    return planar(name, centre + 0.5 * res * normal, normal, width_m, height_m, up, spacing_m)
