# SPDX-License-Identifier: BSD-3-Clause
"""Figures of a documentation mission: the plan over the map (3-D and top view), each object's
coverage as a heat map over its surface, and a contact sheet of the rendered shots."""

from __future__ import annotations

import math
from typing import Any, Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from dronument.mission.planner import MissionPlan


def _colours(n: int) -> list:
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab20")
    return [cmap(i % 20) for i in range(n)]


def plan_figure(plan: MissionPlan, flown_map: Optional[Any] = None):
    """The plan over the map: top view (the map's free space for the vehicle in grey, the tour,
    viewpoints by object, object outlines) and a 3-D view; the flown true path (N x 3, or a
    ClosedLoopResult) when given."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(15, 6.5))
    top = fig.add_subplot(1, 2, 1)
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    free = plan.free_space
    footprint = free.traversable.any(axis=0)
    lo = free.min_corner_m
    ny, nx = footprint.shape
    extent = [lo[0], lo[0] + nx * free.resolution_m, lo[1], lo[1] + ny * free.resolution_m]
    top.imshow(footprint, origin="lower", extent=extent, cmap="Greys", alpha=0.25, vmin=0, vmax=1.5)
    path = np.vstack(
        [plan.home_map, plan.column_top_map] + [leg.waypoints_map for leg in plan.legs]
    )
    top.plot(path[:, 0], path[:, 1], "-", color="0.35", lw=1.0, label="planned tour")
    ax3.plot(path[:, 0], path[:, 1], path[:, 2], "-", color="0.35", lw=0.8)
    if flown_map is not None and len(flown_map):
        p = np.asarray(getattr(flown_map, "p_true_map", flown_map))
        top.plot(p[:, 0], p[:, 1], "-", color="tab:red", lw=0.6, alpha=0.7, label="flown (true)")
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], "-", color="tab:red", lw=0.5, alpha=0.7)
    for colour, (name, views) in zip(_colours(len(plan.viewpoints)), plan.viewpoints.items()):
        obj = plan.objects[name]
        o = obj.outline_map
        top.plot(o[:, 0], o[:, 1], "-", color=colour, lw=2.0)
        ax3.plot(o[:, 0], o[:, 1], o[:, 2], "-", color=colour, lw=2.0)
        cams = np.array([v.p_cam_map for v in views])
        top.scatter(cams[:, 0], cams[:, 1], s=12, color=colour, label=f"{name} ({len(views)})")
        ax3.scatter(cams[:, 0], cams[:, 1], cams[:, 2], s=8, color=colour)
        for v in views[:: max(len(views) // 4, 1)]:
            look = np.array(
                [
                    math.cos(v.pitch_rad) * math.cos(v.yaw_rad),
                    math.cos(v.pitch_rad) * math.sin(v.yaw_rad),
                    math.sin(v.pitch_rad),
                ]
            )
            tip = v.p_cam_map + 0.8 * look
            ax3.plot(*np.c_[v.p_cam_map, tip], color=colour, lw=0.8)
    top.plot(*plan.home_map[:2], "k^", ms=9, label="takeoff / landing")
    top.set_aspect("equal")
    top.set_xlabel("x (m, map)")
    top.set_ylabel("y (m, map)")
    top.set_title(
        f"Plan: {plan.shot_count} shots in {len(plan.sorties)} sortie(s), tour "
        f"{plan.tour_length_m:.0f} m, planned in {plan.planning_s:.1f} s"
    )
    top.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.12), ncol=3)
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.set_title("3-D: viewpoints and where the camera looks")
    every = np.vstack([path] + [o.outline_map for o in plan.objects.values()])
    lo, hi = every.min(axis=0), every.max(axis=0)
    span = float((hi - lo).max())
    mid = 0.5 * (lo + hi)
    ax3.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
    ax3.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
    ax3.set_zlim(min(lo[2], 0.0), min(lo[2], 0.0) + span)
    ax3.set_box_aspect((1, 1, 1))
    fig.tight_layout()
    return fig


def coverage_figure(plan: MissionPlan, counts: dict[str, NDArray[np.int64]], cols: int = 4):
    """Per object, its surface (unrolled: metres along it) coloured by how many shots documented
    each element as asked; grey = not documented."""
    import matplotlib.pyplot as plt

    names = list(counts)
    rows = max(int(math.ceil(len(names) / cols)), 1)
    fig, axes = plt.subplots(
        rows, cols, figsize=(3.8 * cols, 3.4 * rows), squeeze=False, constrained_layout=True
    )
    vmax = max([int(c.max()) for c in counts.values() if len(c)] + [1])
    cmap = plt.get_cmap("viridis").with_extremes(under="0.8")
    image = None
    for ax in axes.ravel()[len(names) :]:
        ax.axis("off")
    for ax, name in zip(axes.ravel(), names):
        obj, c = plan.objects[name], counts[name]
        # The elements lie on a regular grid of the surface coordinates.
        u, v = obj.uv_m[:, 0], obj.uv_m[:, 1]
        us, vs = np.unique(np.round(u, 6)), np.unique(np.round(v, 6))
        grid = np.full((len(vs), len(us)), -1.0)
        grid[np.searchsorted(vs, np.round(v, 6)), np.searchsorted(us, np.round(u, 6))] = c
        du = us[1] - us[0] if len(us) > 1 else obj.spacing_m
        dv = vs[1] - vs[0] if len(vs) > 1 else obj.spacing_m
        extent = [us[0] - du / 2, us[-1] + du / 2, vs[0] - dv / 2, vs[-1] + dv / 2]
        image = ax.imshow(
            grid,
            origin="lower",
            extent=extent,
            cmap=cmap,
            vmin=0.5,
            vmax=vmax,
            interpolation="nearest",
        )
        ax.set_title(f"{name}: {float((c > 0).mean()):.1%}", fontsize=9)
        ax.set_xlabel("along (m)" if obj.kind == "plane" else "along the axis (m)", fontsize=8)
        ax.set_ylabel("up (m)" if obj.kind == "plane" else "around (m)", fontsize=8)
        ax.tick_params(labelsize=7)
    if image is not None:
        fig.colorbar(
            image,
            ax=axes.ravel().tolist(),
            shrink=0.6,
            extend="min",
            label="shots documenting the element (grey: none)",
        )
    return fig


def contact_sheet(
    images: Sequence[NDArray[np.float64]], rows_info: Sequence[dict], cols: int = 6, limit: int = 36
):
    """The rendered shots in a grid, titled with object and sampling distance."""
    import matplotlib.pyplot as plt

    picks = list(range(len(images)))
    if len(picks) > limit:
        picks = np.linspace(0, len(images) - 1, limit).astype(int).tolist()
    rows = max(int(math.ceil(len(picks) / cols)), 1)
    fig, axes = plt.subplots(rows, cols, figsize=(2.6 * cols, 2.0 * rows), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, k in zip(axes.ravel(), picks):
        ax.imshow(images[k], cmap="gray", vmin=0, vmax=1)
        info = rows_info[k]
        gsd = info.get("gsd_mm_per_px")
        ax.set_title(
            f"#{k} {info['object']}\n{gsd if gsd is None else round(gsd, 2)} mm/px", fontsize=7
        )
    fig.tight_layout()
    return fig
