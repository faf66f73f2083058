# SPDX-License-Identifier: BSD-3-Clause
"""Figures a person reads at a glance: maps from above and the side, scans over them."""

from __future__ import annotations

from typing import Optional

import numpy as np

from dronument.map import OccupancyMap


def _slab(center_m: float, origin_m: float, res_m: float, n: int, half_width_m: float = 0.3) -> slice:
    """Index range of the cells within +-half_width_m of a coordinate."""
    k = int(np.clip((center_m - origin_m) / res_m, 0, n - 1))
    half = max(int(round(half_width_m / res_m)), 0)
    return slice(max(k - half, 0), min(k + half + 1, n))


def map_views(
    occupancy_map: OccupancyMap,
    scan_origin_m: Optional[np.ndarray] = None,
    scan_hits_m: Optional[np.ndarray] = None,
    title: str = "",
):
    """A figure with a top view (a horizontal slab around the scan height) and a side section
    (a vertical slab through the sensor, or the map's middle, along x).

    Returns the matplotlib Figure; the caller saves or shows it.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    states, origin = occupancy_map.grid_states()
    res = occupancy_map.resolution_m
    nz, ny, nx = states.shape
    x_edges = origin[0] + np.array([0, nx]) * res
    y_edges = origin[1] + np.array([0, ny]) * res
    z_edges = origin[2] + np.array([0, nz]) * res
    center = scan_origin_m if scan_origin_m is not None else origin + 0.5 * np.array([nx, ny, nz]) * res
    z_slab = _slab(center[2], origin[2], res, nz)
    y_slab = _slab(center[1], origin[1], res, ny)

    fig, (ax_top, ax_side) = plt.subplots(
        2, 1, figsize=(11, 10), gridspec_kw={"height_ratios": [ny, nz]}, constrained_layout=True
    )
    occupied = states == 2
    ax_top.imshow(occupied[z_slab].any(axis=0), origin="lower", cmap="Greys", extent=(*x_edges, *y_edges),
                  interpolation="nearest")
    ax_top.set_title(f"Top view: occupied voxels within ±0.3 m of z = {center[2]:.2f} m")
    ax_side.imshow(occupied[:, y_slab, :].any(axis=1), origin="lower", cmap="Greys", extent=(*x_edges, *z_edges),
                   interpolation="nearest")
    ax_side.set_title(f"Side section: occupied voxels within ±0.3 m of y = {center[1]:.2f} m")
    if scan_hits_m is not None and len(scan_hits_m):
        ax_top.scatter(scan_hits_m[:, 0], scan_hits_m[:, 1], s=4, c="tab:red", label="lidar returns")
        ax_side.scatter(scan_hits_m[:, 0], scan_hits_m[:, 2], s=2, c="tab:red")
    if scan_origin_m is not None:
        ax_top.plot(*scan_origin_m[:2], marker="^", ms=12, c="tab:blue", label="sensor")
        ax_side.plot(scan_origin_m[0], scan_origin_m[2], marker="^", ms=12, c="tab:blue")
    for ax, ylabel in ((ax_top, "y [m]"), (ax_side, "z [m]")):
        ax.set_xlabel("x [m]")
        ax.set_ylabel(ylabel)
        ax.set_aspect("equal")
    if scan_hits_m is not None:
        ax_top.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    if title:
        fig.suptitle(title)
    return fig


def map_overview(octree: OccupancyMap, title: str = "", slice_heights_m: Optional[list[float]] = None):
    """Top view, a few horizontal slices (occupied / free / unknown) and a side view of a map."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    states, origin = octree.grid_states()
    res = octree.resolution_m
    nz, ny, nx = states.shape
    extent_xy = (origin[0], origin[0] + nx * res, origin[1], origin[1] + ny * res)
    extent_xz = (origin[0], origin[0] + nx * res, origin[2], origin[2] + nz * res)
    occupied = states == 2
    z_levels = np.nonzero(occupied.any(axis=(1, 2)))[0]
    z_lo, z_hi = origin[2] + (z_levels[[0, -1]] + 0.5) * res if len(z_levels) else (origin[2], origin[2] + nz * res)
    if slice_heights_m is None:
        slice_heights_m = [float(z_lo + f * (z_hi - z_lo)) for f in (0.1, 0.35, 0.7)]
    states_cmap = ListedColormap(["#f2f2f2", "#a6cee3", "#1f2d3d"])  # unknown, free, occupied

    fig = plt.figure(figsize=(14, 10), constrained_layout=True)
    grid = fig.add_gridspec(3, 3, height_ratios=[ny, ny, nz])
    ax_top = fig.add_subplot(grid[0, :2])
    column = occupied.sum(axis=0)
    ax_top.imshow(column, origin="lower", cmap="Greys", extent=extent_xy, interpolation="nearest",
                  vmax=max(1.0, np.percentile(column[column > 0], 90)) if column.any() else 1.0)
    ax_top.set_title("Top view: occupied voxels per column")
    ax_info = fig.add_subplot(grid[0, 2])
    ax_info.axis("off")
    lo, hi = octree.bounds()
    counts = [(states == v).sum() for v in (2, 1, 0)]
    ax_info.text(0.0, 0.95, "\n".join([
        f"resolution {res:g} m",
        f"bounds x {lo[0]:.1f} .. {hi[0]:.1f} m",
        f"       y {lo[1]:.1f} .. {hi[1]:.1f} m",
        f"       z {lo[2]:.1f} .. {hi[2]:.1f} m",
        f"occupied voxels {counts[0]:,}",
        f"free voxels {counts[1]:,}",
        f"unknown voxels {counts[2]:,}",
        "", "slices: dark occupied, blue free,", "light grey unknown",
    ]), va="top", family="monospace", fontsize=10)
    for i, z in enumerate(slice_heights_m[:3]):
        ax = fig.add_subplot(grid[1, i])
        k = int(np.clip((z - origin[2]) / res, 0, nz - 1))
        ax.imshow(states[k], origin="lower", cmap=states_cmap, vmin=0, vmax=2, extent=extent_xy, interpolation="nearest")
        ax.set_title(f"Slice at z = {origin[2] + (k + 0.5) * res:.2f} m")
    ax_side = fig.add_subplot(grid[2, :])
    row = occupied.sum(axis=1)
    ax_side.imshow(row, origin="lower", cmap="Greys", extent=extent_xz, interpolation="nearest",
                   vmax=max(1.0, np.percentile(row[row > 0], 90)) if row.any() else 1.0)
    ax_side.set_title("Side view: occupied voxels per row along y")
    for ax in fig.axes:
        if ax is not ax_info:
            ax.set_xlabel("x [m]")
            ax.set_ylabel("z [m]" if ax is ax_side else "y [m]")
            ax.set_aspect("equal")
    if title:
        fig.suptitle(title)
    return fig


def localization_figure(occupancy_map: OccupancyMap, track, truth: Optional[tuple] = None, title: str = ""):
    """The estimated track over the map seen from above (coloured by status), and, with a
    reference (t_s, p_map, yaw_rad), the position and heading errors over time."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    states, origin = occupancy_map.grid_states()
    res = occupancy_map.resolution_m
    nz, ny, nx = states.shape
    height = float(np.median(track.p_map[:, 2])) if len(track) else origin[2] + 0.5 * nz * res
    z_slab = _slab(height, origin[2], res, nz, half_width_m=0.5)
    rows = 2 if truth is not None else 1
    fig, axes = plt.subplots(rows, 1, figsize=(11, 5 + 3 * rows), constrained_layout=True,
                             gridspec_kw={"height_ratios": [2, 1][:rows]})
    axes = np.atleast_1d(axes)
    ax = axes[0]
    ax.imshow((states == 2)[z_slab].any(axis=0), origin="lower", cmap="Greys",
              extent=(origin[0], origin[0] + nx * res, origin[1], origin[1] + ny * res), interpolation="nearest")
    colours = {1: ("tab:orange", "searching"), 2: ("tab:green", "converged"), 3: ("tab:red", "lost")}
    if truth is not None:
        ax.plot(truth[1][:, 0], truth[1][:, 1], c="tab:blue", lw=1.5, label="reference")
    for status, (colour, name) in colours.items():
        sel = track.status == status
        if sel.any():
            ax.scatter(track.p_map[sel, 0], track.p_map[sel, 1], s=6, c=colour, label=f"MCL {name}")
    ax.set_title(f"Estimated track over the map (occupied voxels within ±0.5 m of z = {height:.1f} m)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    if truth is not None:
        err, yaw_err = track.errors(*truth)
        t = track.t_s - track.t_s[0]
        ax_e = axes[1]
        ax_e.plot(t, err, c="tab:purple", label="position error [m]")
        ax_e.set_xlabel("time since the first estimate [s]")
        ax_e.set_ylabel("position error [m]")
        ax_e.set_yscale("log")
        ax_y = ax_e.twinx()
        ax_y.plot(t, np.degrees(yaw_err), c="tab:gray", lw=0.8, label="heading error [deg]")
        ax_y.set_ylabel("heading error [deg]")
        ax_e.set_title("Errors against the reference")
        ax_e.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def pipeline_figure(occupancy_map: OccupancyMap, result, truth: Optional[tuple] = None, title: str = ""):
    """The full localizer's output at a glance: the fused path over the map's top view; x, y, z
    and heading over time for the reference, global (MCL), local (ICP) and fused estimates (the
    paper's figure); and, with a reference, the fused position error inside its 3-sigma band."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from dronument.pipeline import pose_errors

    fused, glob, local = result.fused, result.global_track, result.local
    ok = local.status == 1
    states, origin = occupancy_map.grid_states()
    res = occupancy_map.resolution_m
    nz, ny, nx = states.shape
    height = float(np.median(fused.p_map[:, 2])) if len(fused) else origin[2] + 0.5 * nz * res
    z_slab = _slab(height, origin[2], res, nz, half_width_m=0.5)
    fig = plt.figure(figsize=(12, 14), constrained_layout=True)
    grid = fig.add_gridspec(4, 2, height_ratios=[2.2, 1, 1, 1.1])
    ax = fig.add_subplot(grid[0, :])
    ax.imshow((states == 2)[z_slab].any(axis=0), origin="lower", cmap="Greys",
              extent=(origin[0], origin[0] + nx * res, origin[1], origin[1] + ny * res), interpolation="nearest")
    if truth is not None:
        ax.plot(truth[1][:, 0], truth[1][:, 1], c="k", lw=2.5, alpha=0.35, label="reference")
    ax.plot(fused.p_map[:, 0], fused.p_map[:, 1], c="tab:red", lw=1.0, label="fused")
    ax.set_title(f"Fused path over the map (occupied voxels within ±0.5 m of z = {height:.1f} m)")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    t0 = fused.t_s[0] if len(fused) else 0.0
    series = [("x [m]", 0), ("y [m]", 1), ("z [m]", 2), ("heading [deg]", 3)]
    for k, (label, i) in enumerate(series):
        a = fig.add_subplot(grid[1 + k // 2, k % 2])
        if truth is not None:
            ref = np.degrees(np.unwrap(truth[2])) if i == 3 else truth[1][:, i]
            a.plot(truth[0] - t0, ref, c="k", lw=2.5, alpha=0.35, label="reference")
        g = np.degrees(np.unwrap(glob.yaw_rad)) if i == 3 else glob.p_map[:, i]
        a.plot(glob.t_s - t0, g, ".", c="tab:green", ms=3, label="global (MCL)")
        if i != 2 and ok.any():
            loc = np.degrees(np.unwrap(local.pose[ok, 2])) if i == 3 else local.pose[ok, i]
            a.plot(local.t_s[ok] - t0, loc, ".", c="tab:olive", ms=2, label="local (ICP)")
        f = np.degrees(np.unwrap(fused.yaw_rad)) if i == 3 else fused.p_map[:, i]
        a.plot(fused.t_s - t0, f, c="tab:red", lw=1.0, label="fused")
        a.set_ylabel(label)
        a.grid(True, alpha=0.3)
        if k == 0:
            a.legend(fontsize=8)
        if k >= 2:
            a.set_xlabel("time [s]")
    a = fig.add_subplot(grid[3, :])
    if truth is not None and len(fused):
        dp, dyaw = pose_errors(fused.t_s, fused.p_map, fused.yaw_rad, *truth)
        for i, (name, colour) in enumerate([("x", "tab:blue"), ("y", "tab:orange"), ("z", "tab:purple")]):
            sigma = np.sqrt(fused.covariance[:, i, i])
            a.plot(fused.t_s - t0, dp[:, i], c=colour, lw=0.8, label=f"{name} error")
            a.fill_between(fused.t_s - t0, -3 * sigma, 3 * sigma, color=colour, alpha=0.12)
        a.set_ylabel("fused error [m] (band: 3 sigma)")
        a.set_xlabel("time [s]")
        a.legend(fontsize=8, ncol=3)
        a.grid(True, alpha=0.3)
    else:
        a.set_axis_off()
    if title:
        fig.suptitle(title)
    return fig
