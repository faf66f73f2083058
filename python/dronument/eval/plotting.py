# SPDX-License-Identifier: BSD-3-Clause
"""Figures a person reads at a glance: maps from above and the side, scans over them."""

from __future__ import annotations

from typing import Optional

import numpy as np

from dronument.localization.status import LocalStatus
from dronument.map.occupancy import OccupancyMap


def _slab(
    center_m: float, origin_m: float, res_m: float, n: int, half_width_m: float = 0.3
) -> slice:
    """Index range of the cells within +-half_width_m of a coordinate."""
    k = int(np.clip((center_m - origin_m) / res_m, 0, n - 1))
    half = max(int(round(half_width_m / res_m)), 0)
    return slice(max(k - half, 0), min(k + half + 1, n))


def top_view(
    ax, occupancy_map: OccupancyMap, height_m: Optional[float], half_width_m: float = 0.5
) -> float:
    """Occupied voxels within +-half_width_m of a height, seen from above, on `ax`; returns the
    height used (the map's middle when None)."""
    states, origin = occupancy_map.grid_states()
    res = occupancy_map.resolution_m
    nz, ny, nx = states.shape
    height = origin[2] + 0.5 * nz * res if height_m is None else float(height_m)
    z_slab = _slab(height, origin[2], res, nz, half_width_m=half_width_m)
    ax.imshow(
        (states == 2)[z_slab].any(axis=0),
        origin="lower",
        cmap="Greys",
        extent=(origin[0], origin[0] + nx * res, origin[1], origin[1] + ny * res),
        interpolation="nearest",
    )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")
    return height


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
    center = (
        scan_origin_m if scan_origin_m is not None else origin + 0.5 * np.array([nx, ny, nz]) * res
    )
    z_slab = _slab(center[2], origin[2], res, nz)
    y_slab = _slab(center[1], origin[1], res, ny)

    fig, (ax_top, ax_side) = plt.subplots(
        2, 1, figsize=(11, 10), gridspec_kw={"height_ratios": [ny, nz]}, constrained_layout=True
    )
    occupied = states == 2
    ax_top.imshow(
        occupied[z_slab].any(axis=0),
        origin="lower",
        cmap="Greys",
        extent=(*x_edges, *y_edges),
        interpolation="nearest",
    )
    ax_top.set_title(f"Top view: occupied voxels within ±0.3 m of z = {center[2]:.2f} m")
    ax_side.imshow(
        occupied[:, y_slab, :].any(axis=1),
        origin="lower",
        cmap="Greys",
        extent=(*x_edges, *z_edges),
        interpolation="nearest",
    )
    ax_side.set_title(f"Side section: occupied voxels within ±0.3 m of y = {center[1]:.2f} m")
    if scan_hits_m is not None and len(scan_hits_m):
        ax_top.scatter(
            scan_hits_m[:, 0], scan_hits_m[:, 1], s=4, c="tab:red", label="lidar returns"
        )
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


def map_overview(
    octree: OccupancyMap, title: str = "", slice_heights_m: Optional[list[float]] = None
):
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
    z_lo, z_hi = (
        origin[2] + (z_levels[[0, -1]] + 0.5) * res
        if len(z_levels)
        else (origin[2], origin[2] + nz * res)
    )
    if slice_heights_m is None:
        slice_heights_m = [float(z_lo + f * (z_hi - z_lo)) for f in (0.1, 0.35, 0.7)]
    states_cmap = ListedColormap(["#f2f2f2", "#a6cee3", "#1f2d3d"])  # unknown, free, occupied

    fig = plt.figure(figsize=(14, 10), constrained_layout=True)
    grid = fig.add_gridspec(3, 3, height_ratios=[ny, ny, nz])
    ax_top = fig.add_subplot(grid[0, :2])
    column = occupied.sum(axis=0)
    ax_top.imshow(
        column,
        origin="lower",
        cmap="Greys",
        extent=extent_xy,
        interpolation="nearest",
        vmax=max(1.0, np.percentile(column[column > 0], 90)) if column.any() else 1.0,
    )
    ax_top.set_title("Top view: occupied voxels per column")
    ax_info = fig.add_subplot(grid[0, 2])
    ax_info.axis("off")
    lo, hi = octree.bounds()
    counts = [(states == v).sum() for v in (2, 1, 0)]
    ax_info.text(
        0.0,
        0.95,
        "\n".join(
            [
                f"resolution {res:g} m",
                f"bounds x {lo[0]:.1f} .. {hi[0]:.1f} m",
                f"       y {lo[1]:.1f} .. {hi[1]:.1f} m",
                f"       z {lo[2]:.1f} .. {hi[2]:.1f} m",
                f"occupied voxels {counts[0]:,}",
                f"free voxels {counts[1]:,}",
                f"unknown voxels {counts[2]:,}",
                "",
                "slices: dark occupied, blue free,",
                "light grey unknown",
            ]
        ),
        va="top",
        family="monospace",
        fontsize=10,
    )
    for i, z in enumerate(slice_heights_m[:3]):
        ax = fig.add_subplot(grid[1, i])
        k = int(np.clip((z - origin[2]) / res, 0, nz - 1))
        ax.imshow(
            states[k],
            origin="lower",
            cmap=states_cmap,
            vmin=0,
            vmax=2,
            extent=extent_xy,
            interpolation="nearest",
        )
        ax.set_title(f"Slice at z = {origin[2] + (k + 0.5) * res:.2f} m")
    ax_side = fig.add_subplot(grid[2, :])
    row = occupied.sum(axis=1)
    ax_side.imshow(
        row,
        origin="lower",
        cmap="Greys",
        extent=extent_xz,
        interpolation="nearest",
        vmax=max(1.0, np.percentile(row[row > 0], 90)) if row.any() else 1.0,
    )
    ax_side.set_title("Side view: occupied voxels per row along y")
    for ax in fig.axes:
        if ax is not ax_info:
            ax.set_xlabel("x [m]")
            ax.set_ylabel("z [m]" if ax is ax_side else "y [m]")
            ax.set_aspect("equal")
    if title:
        fig.suptitle(title)
    return fig


def localization_figure(
    occupancy_map: OccupancyMap, track, truth: Optional[tuple] = None, title: str = ""
):
    """The estimated track over the map seen from above (coloured by status), and, with a
    reference (t_s, p_map, yaw_rad), the position and heading errors over time."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    rows = 2 if truth is not None else 1
    fig, axes = plt.subplots(
        rows,
        1,
        figsize=(11, 5 + 3 * rows),
        constrained_layout=True,
        gridspec_kw={"height_ratios": [2, 1][:rows]},
    )
    axes = np.atleast_1d(axes)
    ax = axes[0]
    height = top_view(
        ax, occupancy_map, float(np.median(track.p_map[:, 2])) if len(track) else None
    )
    colours = {
        1: ("tab:orange", "searching"),
        2: ("tab:green", "converged"),
        3: ("tab:red", "lost"),
        4: ("tab:purple", "ambiguous"),
    }
    reference = _as_reference(truth) if truth is not None else None
    if reference is not None:
        ax.plot(
            reference.p_map[:, 0], reference.p_map[:, 1], c="tab:blue", lw=1.5, label="reference"
        )
    for status, (colour, name) in colours.items():
        sel = track.status == status
        if sel.any():
            ax.scatter(track.p_map[sel, 0], track.p_map[sel, 1], s=6, c=colour, label=f"MCL {name}")
    ax.set_title(
        f"Estimated track over the map (occupied voxels within ±0.5 m of z = {height:.1f} m)"
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    if reference is not None:
        valid, dp, dyaw = reference.errors(track.t_s, track.p_map, track.yaw_rad)
        err, yaw_err = np.linalg.norm(dp, axis=1)[valid], np.abs(dyaw[valid])
        t = (track.t_s - track.t_s[0])[valid]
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


def _as_reference(truth):
    """A :class:`dronument.eval.reference.Reference` from one, or from a (t_s, p_map, yaw_rad)
    tuple."""
    from dronument.eval.reference import Reference

    return truth if isinstance(truth, Reference) else Reference(*truth, max_gap_s=np.inf)


def pipeline_figure(occupancy_map: OccupancyMap, result, truth=None, title: str = ""):
    """The full localizer's output at a glance: the fused path over the map's top view; x, y, z
    and heading over time for the reference, global (MCL), local (ICP) and fused estimates (the
    paper's figure); and, with a reference, the fused position error inside its 3-sigma band."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fused, glob, local = result.fused, result.global_track, result.local
    if truth is not None:
        ref = _as_reference(truth)
        truth = (ref.t_s, ref.p_map, ref.yaw_rad)
    ok = local.status == LocalStatus.OK
    fig = plt.figure(figsize=(12, 14), constrained_layout=True)
    grid = fig.add_gridspec(4, 2, height_ratios=[2.2, 1, 1, 1.1])
    ax = fig.add_subplot(grid[0, :])
    height = top_view(
        ax, occupancy_map, float(np.median(fused.p_map[:, 2])) if len(fused) else None
    )
    if truth is not None:
        ax.plot(truth[1][:, 0], truth[1][:, 1], c="k", lw=2.5, alpha=0.35, label="reference")
    ax.plot(fused.p_map[:, 0], fused.p_map[:, 1], c="tab:red", lw=1.0, label="fused")
    ax.set_title(f"Fused path over the map (occupied voxels within ±0.5 m of z = {height:.1f} m)")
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
        valid, p_ref, _ = _as_reference(truth).at(fused.t_s)
        dp = np.where(
            valid[:, None], fused.p_map - p_ref, np.nan
        )  # gaps in the reference stay gaps
        for i, (name, colour) in enumerate(
            [("x", "tab:blue"), ("y", "tab:orange"), ("z", "tab:purple")]
        ):
            sigma = np.sqrt(fused.covariance[:, i, i])
            a.plot(fused.t_s - t0, dp[:, i], c=colour, lw=0.8, label=f"{name} error")
            a.fill_between(fused.t_s - t0, -3 * sigma, 3 * sigma, color=colour, alpha=0.12)
        sigmas = np.sqrt(fused.covariance[:, [0, 1, 2], [0, 1, 2]])
        lim = max(
            1.5 * float(np.nanmax(np.abs(dp))) if np.isfinite(dp).any() else 0.0,
            3.0 * float(np.median(sigmas)),
        )
        a.set_ylim(-lim, lim)  # the wide band of the first seconds would flatten the errors
        a.set_ylabel("fused error [m] (band: 3 sigma)")
        a.set_xlabel("time [s]")
        a.legend(fontsize=8, ncol=3)
        a.grid(True, alpha=0.3)
    else:
        a.set_axis_off()
    if title:
        fig.suptitle(title)
    return fig


def trials_overview(occupancy_map: OccupancyMap, paths: dict[str, np.ndarray], title: str = ""):
    """Several reference paths (name -> N x 3, map frame) over the map's top view, each with its
    start marked."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(12, 6), constrained_layout=True)
    heights = [float(np.median(p[:, 2])) for p in paths.values()]
    height = top_view(ax, occupancy_map, float(np.median(heights)) if heights else None)
    for (name, p), colour in zip(
        paths.items(), ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
    ):
        ax.plot(p[:, 0], p[:, 1], c=colour, lw=1.6, label=name)
        ax.plot(p[0, 0], p[0, 1], "o", c=colour, ms=7, mec="k")
    ax.set_title(
        title
        or "Flown paths over the map (occupied voxels within ±0.5 m of "
        f"z = {height:.1f} m; o: takeoff)"
    )
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    return fig


#: Two-sided 95 % bounds of a chi-square variable with 3 and 4 degrees of freedom (one sample).
CHI2_95 = {3: (0.2158, 9.348), 4: (0.4844, 11.143)}


def nees_figure(series: dict[str, tuple[np.ndarray, np.ndarray]], dof: int, title: str = ""):
    """Consistency at a glance: NEES over time per run (name -> (t_s, nees)) on a log scale with
    the chi-square 95 % band of `dof` degrees of freedom and its mean; right, the histogram of
    all samples against the share expected inside the band."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    if dof not in CHI2_95:
        raise ValueError(f"NEES bounds are tabulated for 3 and 4 degrees of freedom, got {dof}")
    lo, hi = CHI2_95[dof]
    fig, (ax, ax_h) = plt.subplots(
        1, 2, figsize=(13, 4.5), constrained_layout=True, gridspec_kw={"width_ratios": [2.2, 1]}
    )
    everything = []
    for (name, (t, v)), colour in zip(
        series.items(), ("tab:blue", "tab:orange", "tab:green", "tab:red")
    ):
        if len(t):
            inside = np.mean((v >= lo) & (v <= hi))
            ax.plot(
                t - t[0],
                v,
                lw=0.6,
                c=colour,
                label=f"{name}: mean {np.mean(v):.2f}, {inside:.0%} in band",
            )
            everything.append(v)
    ax.axhspan(lo, hi, color="tab:green", alpha=0.1, label=f"chi-square({dof}) 95 % band")
    ax.axhline(dof, c="k", lw=1, ls="--", label=f"expected mean {dof}")
    ax.set_yscale("log")
    ax.set_xlabel("time since the first estimate [s]")
    ax.set_ylabel("NEES")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="upper right")
    if everything:
        v = np.concatenate(everything)
        bins = np.logspace(np.log10(max(v.min(), 1e-3)), np.log10(max(v.max(), hi * 2)), 50)
        ax_h.hist(v, bins=bins, color="tab:gray")
        ax_h.set_xscale("log")
        for bound in (lo, hi):
            ax_h.axvline(bound, c="tab:green", lw=1.2)
        ax_h.set_title(
            f"all samples: {np.mean((v >= lo) & (v <= hi)):.0%} inside the band (95 % if "
            "consistent)",
            fontsize=9,
        )
        ax_h.set_xlabel("NEES")
        ax_h.set_ylabel("samples")
    if title:
        fig.suptitle(title)
    return fig


def errors_figure(errors: dict, outages_s: Optional[list] = None, title: str = ""):
    """Translation and absolute yaw errors over time per stage (name -> StageErrors), with the
    reference's outages shaded."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, (ax, ax_y) = plt.subplots(2, 1, figsize=(12, 6.5), sharex=True, constrained_layout=True)
    colours = {"global": "tab:green", "local": "tab:olive", "fused": "tab:red"}
    starts = [e.t_s[0] for e in errors.values() if len(e.t_s)]
    t0 = min(starts) if starts else 0.0
    for name, e in errors.items():
        if not len(e.t_s):
            continue
        style = (
            dict(c=colours.get(name), lw=1.0)
            if name == "fused"
            else dict(c=colours.get(name), ls="", marker=".", ms=3)
        )
        ax.plot(e.t_s - t0, np.linalg.norm(e.error_m, axis=1), label=name, **style)
        ax_y.plot(e.t_s - t0, np.degrees(np.abs(e.yaw_error_rad)), label=name, **style)
    for a in (ax, ax_y):
        for start, end in outages_s or []:
            a.axvspan(start - t0, end - t0, color="k", alpha=0.08)
        a.grid(True, alpha=0.3)
    ax.set_ylabel("translation error [m]")
    ax_y.set_ylabel("absolute yaw error [deg]")
    ax_y.set_xlabel("time [s]" + (" (grey: reference outages)" if outages_s else ""))
    ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def stages_figure(reference, tracks: dict, title: str = ""):
    """The paper's figure from any estimates: x, y, z and heading over time for the reference
    (a :class:`dronument.eval.paper_table.Reference`) and each stage
    (name -> (t_s, p_map, yaw_rad))."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    colours = {"global": "tab:green", "local": "tab:olive", "fused": "tab:red"}
    fig, axes = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True, constrained_layout=True)
    t0 = reference.t_s[0]
    for i, (a, label) in enumerate(zip(axes.flat, ("x [m]", "y [m]", "z [m]", "heading [deg]"))):
        ref = np.degrees(np.unwrap(reference.yaw_rad)) if i == 3 else reference.p_map[:, i]
        a.plot(reference.t_s - t0, ref, c="k", lw=2.5, alpha=0.35, label=reference.label)
        for name, (t, p, yaw) in tracks.items():
            if not len(t):
                continue
            v = np.degrees(np.unwrap(yaw)) if i == 3 else np.asarray(p)[:, i]
            style = dict(lw=1.0) if name == "fused" else dict(ls="", marker=".", ms=2.5)
            a.plot(np.asarray(t) - t0, v, c=colours.get(name), label=name, **style)
        a.set_ylabel(label)
        a.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    for a in axes[1]:
        a.set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return fig
