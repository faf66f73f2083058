# SPDX-License-Identifier: BSD-3-Clause
"""The `dronument` command line."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

app = typer.Typer(
    help="Dronument: localize micro aerial vehicles in historical monuments.", no_args_is_help=True
)
map_app = typer.Typer(
    help="Maps: prepare them from laser surveys, inspect and draw them.", no_args_is_help=True
)
app.add_typer(map_app, name="map")
mission_app = typer.Typer(
    help="Documentation missions: plan them over the map and fly them in the closed loop.",
    no_args_is_help=True,
)
app.add_typer(mission_app, name="mission")


@app.command()
def demo(
    output: Path = typer.Option(
        Path("out/demo"), "-o", "--output", help="Folder for report.md, metrics.json and figures."
    ),
    seed: int = typer.Option(0, help="Seed of the procedural church."),
) -> None:
    """The paper's three trials in the default church, end to end: map from a simulated survey,
    simulated flights, full localization and evaluation; writes DIR/report.md, DIR/metrics.json
    and the figures."""
    from dronument.eval.demo import run

    result = run(output, seed=seed)
    for trial in result.trials:
        fused = trial.stages.get("fused")
        if fused is not None:
            typer.echo(
                f"  {trial.name}: {trial.length_m:.2f} m, fused RMSE "
                f"{fused.rmse_translation_m:.3f} m / {fused.rmse_yaw_deg:.2f} deg, max "
                f"{fused.max_translation_error_m:.3f} m / {fused.max_yaw_error_deg:.2f} deg"
            )
    typer.echo(f"  localization {result.realtime_factor:.0f}x real time")
    typer.echo(f"report: {result.report.resolve()}")
    typer.echo(f"metrics: {result.metrics.resolve()}")


def _fail(error: Exception) -> None:
    typer.echo(f"error: {error}", err=True)
    raise typer.Exit(code=2)


def _load_octree(path: Path):
    """The octree of a .dmap map or of an OctoMap .bt/.ot file."""
    from dronument.map.localization_map import LocalizationMap
    from dronument.map.occupancy import OccupancyMap

    try:
        if path.suffix == ".dmap":
            return LocalizationMap.load(path).octree
        return OccupancyMap.load(path)
    except (FileNotFoundError, ValueError) as error:
        _fail(error)


@map_app.command("prepare")
def map_prepare(
    inputs: list[Path] = typer.Argument(
        ..., help="Survey files: E57, LAS/LAZ, PCD, PLY, XYZ/CSV/TXT/PTS, BT/OT."
    ),
    output: Path = typer.Option(..., "-o", "--output", help="The map file to write (.dmap)."),
    granularity: float = typer.Option(0.10, help="Map voxel size in metres."),
    outlier_std: float = typer.Option(
        2.0, help="Statistical outlier threshold in standard deviations."
    ),
    ground: bool = typer.Option(
        True, help="Inject the fitted floor plane where the floor has holes."
    ),
    shift: str = typer.Option(
        "auto", help="Local origin: 'auto' (georeferenced clouds), 'none', or 'x,y,z'."
    ),
) -> None:
    """Prepare a localization map from a terrestrial laser survey."""
    from dronument.map.prepare import PrepareParams, prepare_map

    if output.suffix != ".dmap":
        _fail(ValueError(f"the map file must end in .dmap, got '{output.name}'"))
    try:
        origin_shift = (
            shift if shift in ("auto", "none") else tuple(float(v) for v in shift.split(","))
        )
        params = PrepareParams(
            granularity_m=granularity,
            outlier_std=outlier_std,
            ground_injection=ground,
            origin_shift=origin_shift,
        )
        prepared = prepare_map(inputs, params)
        prepared.save(output)
    except (FileNotFoundError, ValueError) as error:
        _fail(error)
    stats = prepared.stats
    typer.echo(f"map written to {output.resolve()}")
    typer.echo(
        f"  {stats['raw_points']:,} raw points -> {stats['map_points']:,} map points "
        f"+ {stats['ground_points']:,} injected ground points at {granularity:g} m"
    )


@map_app.command("show")
def map_show(
    path: Path = typer.Argument(..., help="A .dmap map or an OctoMap .bt/.ot file."),
    output: Path = typer.Option(..., "-o", "--output", help="PNG file to write."),
) -> None:
    """Draw a map: top view, horizontal slices and a side view."""
    import matplotlib.pyplot as plt

    from dronument.eval.plotting import map_overview

    octree = _load_octree(path)
    fig = map_overview(octree, title=str(path.name))
    fig.savefig(output, dpi=100)
    plt.close(fig)
    typer.echo(f"figure written to {output.resolve()}")


@map_app.command("info")
def map_info(
    path: Path = typer.Argument(..., help="A .dmap map or an OctoMap .bt/.ot file."),
) -> None:
    """Print resolution, bounds and leaf counts of a map."""
    import numpy as np

    occupancy_map = _load_octree(path)
    lo, hi = occupancy_map.bounds()
    typer.echo(f"{path}: resolution {occupancy_map.resolution_m:g} m")
    typer.echo(f"  bounds min {np.round(lo, 3).tolist()} max {np.round(hi, 3).tolist()} m")
    typer.echo(f"  leaves {occupancy_map.num_leaves}, occupied {occupancy_map.num_occupied_leaves}")


@app.command()
def survey(
    output: Path = typer.Option(..., "-o", "--output", help="Cloud file to write (.ply or .pcd)."),
    world: str = typer.Option(
        "church", help="'church' (the procedural default) or an OctoMap .bt/.ot file."
    ),
    stations: int = typer.Option(4, help="Scanner stations (church: along the nave)."),
    step: float = typer.Option(0.2, help="Angular step of the scanner in degrees."),
    seed: int = typer.Option(0, help="Seed of the church and of the scanner noise."),
    loft: bool = typer.Option(True, help="Church: one more station on the choir loft."),
) -> None:
    """Simulate a terrestrial laser survey of a world.

    Writes its cloud, and the stations in a .json file of the same name.
    """
    import json

    from dronument.io import write_cloud
    from dronument.sim.survey import TlsScanner, church_stations, simulate_survey

    try:
        if world == "church":
            from dronument.sim.world import church

            target, origins = church(seed=seed), church_stations(count=stations, loft=loft)
        else:
            import numpy as np

            target = _load_octree(Path(world))
            lo, hi = target.bounds()
            origins = np.linspace(lo + 0.25 * (hi - lo), hi - 0.25 * (hi - lo), stations)
            origins[:, 2] = lo[2] + 0.5 * (hi[2] - lo[2])
        cloud = simulate_survey(
            target, origins, TlsScanner(azimuth_step_deg=step, elevation_step_deg=step), seed=seed
        )
        write_cloud(cloud, output)
    except (FileNotFoundError, ValueError) as error:
        _fail(error)
    sidecar = output.with_suffix(".stations.json")
    sidecar.write_text(
        json.dumps({"station_origins_m": cloud.station_origins_m.tolist()}, indent=2)
    )
    typer.echo(f"{len(cloud):,} points written to {output.resolve()} (stations in {sidecar.name})")


@app.command()
def config(fmt: str = typer.Option("yaml", "--format", help="'yaml' or 'json'.")) -> None:
    """Print the default settings of every section (world, survey, map preparation, sensors,
    localizer, ICP target); edit and pass them back with --config."""
    from dronument import config as settings

    try:
        typer.echo(settings.dump(settings.defaults(), fmt))
    except ValueError as error:
        _fail(error)


def _load_config(path: Optional[Path]) -> dict:
    from dronument import config as settings

    if path is None:
        return {name: cls() for name, cls in settings._sections().items()}
    try:
        return settings.load(path)
    except (FileNotFoundError, ValueError) as error:
        _fail(error)


@app.command()
def simulate(
    output: Path = typer.Option(
        ..., "-o", "--output", help="Flight log to write: a ROS 2 bag folder (MCAP)."
    ),
    trial: int = typer.Option(1, help="The paper's church trial 1, 2 or 3 (ignored with --tum)."),
    tum: Path = typer.Option(
        None, help="Replay a real UAV flight shape from a TUM trajectory file instead."
    ),
    seed: int = typer.Option(0, help="Seed of the church and of every sensor's noise."),
    people: int = typer.Option(0, help="People walking in the nave under the flight."),
    dust: float = typer.Option(0.0, help="Probability per beam of an early return from dust."),
    moved: bool = typer.Option(False, help="Move the pews 0.3 m since the survey."),
    config_file: Optional[Path] = typer.Option(
        None, "--config", help="Settings file (see `dronument config`)."
    ),
) -> None:
    """Fly a trajectory through the default church and record every sensor stream."""
    from dronument.eval.closed_loop import nave_walkers
    from dronument.io.flightlog import write_flight
    from dronument.sim.flight import WorldEffects, simulate_flight
    from dronument.sim.trajectory import paper_trial, replay_tum
    from dronument.sim.world import church

    try:
        world = church(seed=seed)
        trajectory = replay_tum(tum, world) if tum else paper_trial(trial, world)
        effects = WorldEffects(
            walkers=nave_walkers(
                people, seed, [trajectory.p_world[0, :2], trajectory.p_world[-1, :2]]
            ),
            dust_probability=dust,
            moved_labels=("pew",) if moved else (),
            moved_offset_m=(0.3, 0.0, 0.0),
        )
        name = tum.stem if tum else f"trial{trial}"
        sensors = _load_config(config_file)["sensors"]
        flight = simulate_flight(
            world, trajectory, sensors=sensors, effects=effects, seed=seed, name=name
        )
        write_flight(flight, output)
    except (FileNotFoundError, FileExistsError, ValueError) as error:
        _fail(error)
    typer.echo(
        f"{flight.duration_s:.1f} s flight ({trajectory.length_m:.2f} m) written to "
        f"{output.resolve()}"
    )


@app.command()
def localize(
    map_path: Path = typer.Argument(..., help="The prepared map (.dmap) to localize in."),
    log: Path = typer.Argument(
        ..., help="Flight log: a ROS 2 bag folder (MCAP or SQLite) or a ROS 1 .bag."
    ),
    output: Path = typer.Option(
        ...,
        "-o",
        "--output",
        help="CSV of the estimates to write (a PNG figure and, for the full pipeline, "
        "one TUM file per stage beside it).",
    ),
    initial: str = typer.Option(
        "", help="Track from 'x,y,z,yaw' (map frame) instead of a global start."
    ),
    seed: int = typer.Option(0, help="Seed of the particle filter."),
    config_file: Optional[Path] = typer.Option(
        None, "--config", help="Settings file (see `dronument config`)."
    ),
    stage: str = typer.Option(
        "full", help="'full': MCL, local refinement and Kalman filter; 'global': MCL alone."
    ),
) -> None:
    """Localize a flight in a map (the full pipeline, or MCL alone); compare with its ground truth
    (in the log) when there is one."""
    lmap, flight, out = _run_localizer(map_path, log, initial, seed, config_file, stage)
    truth = _flight_truth(flight, lmap)
    output.parent.mkdir(parents=True, exist_ok=True)
    title = f"{log.name} in {map_path.name}"
    if stage == "full":
        _write_pipeline_outputs(output, out, lmap.octree, truth, title)
        _print_pipeline_summary(output, out, truth)
    else:
        _write_global_outputs(output, out, lmap.octree, truth, title)
        _print_global_summary(output, out, truth)


def _run_localizer(
    map_path: Path,
    log: Path,
    initial: str,
    seed: int,
    config_file: Optional[Path],
    stage: str,
):
    """The map, the flight and the localizer's output (a PipelineResult or a GlobalTrack)."""
    from dronument.io.flightlog import read_flight
    from dronument.map.localization_map import LocalizationMap

    try:
        if stage not in ("full", "global"):
            raise ValueError(f"--stage must be 'full' or 'global', got {stage!r}")
        lmap = LocalizationMap.load(map_path)
        flight = read_flight(log, require=("scan", "imu"))
        loc = _make_localizer(lmap, _load_config(config_file), stage, seed)
        if initial:
            loc.set_initial_pose(*_initial_pose(initial))
        out = loc.run(flight)
    except (FileNotFoundError, ValueError) as error:
        _fail(error)
    return lmap, flight, out


def _make_localizer(lmap, config: dict, stage: str, seed: int):
    """The full pipeline or, for stage 'global', MCL alone."""
    from dronument.localization import GlobalLocalizer, Localizer

    if stage == "full":
        return Localizer(lmap, config["pipeline"], config["localizer"], config["target"], seed=seed)
    return GlobalLocalizer(lmap, config["localizer"], seed=seed)


def _initial_pose(initial: str) -> tuple[list[float], float]:
    """Position and yaw of an --initial 'x,y,z,yaw'."""
    values = [float(v) for v in initial.split(",")]
    if len(values) != 4:
        raise ValueError(f"--initial needs x,y,z,yaw, got {initial!r}")
    return values[:3], values[3]


def _flight_truth(flight, lmap):
    """The flight's ground truth in the map frame, or None when the log has none."""
    from dronument.eval.reference import Reference

    if len(flight.truth_stamp_s) >= 2:
        return Reference.from_flight(flight, lmap.origin_shift_m)
    return None


def _sigmas(covariance):
    """Standard deviations of x, y, z and yaw from (N, >=4, >=4) covariances."""
    import numpy as np

    return np.sqrt(covariance[:, [0, 1, 2, 3], [0, 1, 2, 3]])


def _write_pipeline_outputs(output: Path, out, octree, truth, title: str) -> None:
    """The full pipeline's CSV of fused estimates, its figure and one TUM file per stage."""
    import numpy as np

    from dronument.eval.plotting import pipeline_figure

    fused = out.fused
    if len(fused) == 0:
        _fail(ValueError("MCL never converged: no fused estimate (try --initial or a longer log)"))
    table = np.column_stack(
        [fused.t_s, fused.p_map, fused.yaw_rad, fused.status, _sigmas(fused.covariance)]
    )
    np.savetxt(
        output,
        table,
        delimiter=",",
        fmt="%.6f",
        header="t_s,x_m,y_m,z_m,yaw_rad,status,sigma_x_m,sigma_y_m,sigma_z_m,sigma_yaw_rad",
        comments="",
    )
    pipeline_figure(octree, out, truth, title=title).savefig(output.with_suffix(".png"), dpi=100)
    _write_stage_tums(output, out)


def _write_stage_tums(output: Path, out) -> None:
    """OUTPUT_global/local/fused.tum beside the CSV."""
    from dronument.eval.paper_table import stage_tracks
    from dronument.io.tum import write_tum

    for name, (t, p, yaw) in stage_tracks(out).items():
        write_tum(output.with_name(f"{output.stem}_{name}.tum"), t, p, yaw)


def _print_pipeline_summary(output: Path, out, truth) -> None:
    """What was written, the fused status shares, ICP acceptance and the fused errors."""
    import numpy as np

    from dronument.localization import FusedStatus, LocalStatus

    fused = out.fused
    typer.echo(
        f"{len(fused)} fused estimates written to {output.resolve()} (figure "
        f"{output.with_suffix('.png').name}; TUM files {output.stem}_global/local/fused.tum); "
        "status: "
        + ", ".join(
            f"{s.label} {np.mean(fused.status == s):.0%}"
            for s in FusedStatus
            if (fused.status == s).any()
        )
    )
    typer.echo(
        f"  local refinement accepted {np.mean(out.local.status == LocalStatus.OK):.0%} of "
        f"{len(out.local)} runs"
    )
    if truth is not None:
        _print_fused_errors(fused, truth)


def _print_fused_errors(fused, truth) -> None:
    import numpy as np

    valid, dp, dyaw = truth.errors(fused.t_s, fused.p_map, fused.yaw_rad)
    err, dyaw = np.linalg.norm(dp[valid], axis=1), dyaw[valid]
    typer.echo(
        f"  fused: position RMSE {np.sqrt(np.mean(err**2)):.3f} m (max {err.max():.3f} m), "
        f"heading RMSE {np.degrees(np.sqrt(np.mean(dyaw**2))):.2f} deg"
    )


def _write_global_outputs(output: Path, track, octree, truth, title: str) -> None:
    """MCL's CSV of estimates and its figure."""
    import numpy as np

    from dronument.eval.plotting import localization_figure

    if len(track) == 0:
        _fail(
            ValueError(
                "no MCL update happened: the log has no usable scans after its first IMU reading"
            )
        )
    table = np.column_stack(
        [
            track.t_s,
            track.p_map,
            track.yaw_rad,
            track.status,
            track.particles,
            _sigmas(track.covariance),
        ]
    )
    np.savetxt(
        output,
        table,
        delimiter=",",
        fmt="%.6f",
        header="t_s,x_m,y_m,z_m,yaw_rad,status,particles,sigma_x_m,sigma_y_m,sigma_z_m,sigma_yaw_rad",
        comments="",
    )
    figure = localization_figure(octree, track, truth, title=title)
    figure.savefig(output.with_suffix(".png"), dpi=110)


def _print_global_summary(output: Path, track, truth) -> None:
    """What was written, when MCL converged and its errors while converged."""
    import numpy as np

    from dronument.localization import MclStatus

    converged = np.flatnonzero(track.status == MclStatus.CONVERGED)
    typer.echo(
        f"{len(track)} estimates written to {output.resolve()} (figure "
        f"{output.with_suffix('.png').name})"
    )
    if len(converged):
        typer.echo(
            f"  converged {track.t_s[converged[0]] - track.t_s[0]:.1f} s after the first scan"
        )
    if truth is not None:
        _print_converged_errors(track, truth)


def _print_converged_errors(track, truth) -> None:
    import numpy as np

    from dronument.localization import MclStatus

    valid, dp, dyaw = truth.errors(track.t_s, track.p_map, track.yaw_rad)
    err, yaw_err = np.linalg.norm(dp, axis=1), np.abs(dyaw)
    done = (track.status == MclStatus.CONVERGED) & valid
    if done.any():
        typer.echo(
            f"  while converged: position RMSE {np.sqrt(np.mean(err[done] ** 2)):.3f} m, "
            f"heading RMSE {np.degrees(np.sqrt(np.mean(yaw_err[done] ** 2))):.2f} deg"
        )


@app.command()
def evaluate(
    reference: Path = typer.Argument(
        ..., help="Ground truth: a flight log (ROS 2 bag folder or ROS 1 .bag) or a TUM file."
    ),
    estimates: list[Path] = typer.Argument(
        ...,
        help="Estimates: TUM files or CSVs of `dronument localize`; a name "
        "ending in _global, _local or _fused gives the stage.",
    ),
    map_path: Optional[Path] = typer.Option(
        None,
        "--map",
        help="The map (.dmap) the estimates are in: its origin "
        "shift moves a log's ground truth into the map frame.",
    ),
    output: Optional[Path] = typer.Option(
        None, "-o", "--output", help="Folder for metrics.json and errors.png."
    ),
    name: str = typer.Option("", help="Trial name in the table (default: the reference's stem)."),
    max_gap: float = typer.Option(0.5, help="Reference samples farther apart (s) bound an outage."),
    max_diff: float = typer.Option(
        0.01, help="APE/RPE: stamps match within this many seconds (evo's default)."
    ),
    delta: float = typer.Option(1.0, help="RPE: path-length delta in metres."),
) -> None:
    """The paper's table for estimates against a reference, plus APE (SE(3)-aligned) and RPE with
    the conventions of the evo package: in 6 DoF for estimates with an attitude, in 4 DoF
    (position and heading) for estimates whose roll and pitch are zero, as the localizer's."""
    ref, t_ref, poses_ref, tracks, poses, trial = _evaluation_inputs(
        reference, estimates, map_path, name, max_gap
    )
    _print_table(trial)
    evo = _evo_summaries(poses, t_ref, poses_ref, max_diff, delta)
    if output is not None:
        _write_evaluation(output, trial, evo, tracks, ref, reference, estimates)


def _evaluation_inputs(
    reference: Path,
    estimates: list[Path],
    map_path: Optional[Path],
    name: str,
    max_gap: float,
):
    """The reference (and its stamps and poses), the estimates by stage as (times, positions,
    headings) and as (times, poses), and their evaluation."""
    from dronument.eval.evo import yaw_of
    from dronument.eval.paper_table import evaluate_tracks

    try:
        shift = _map_shift(map_path)
        ref, t_ref, poses_ref = _read_reference(reference, shift, max_gap)
        poses = _read_tracks(estimates)
        tracks = {k: (t, P[:, :3, 3], yaw_of(P)) for k, (t, P) in poses.items()}
        trial = evaluate_tracks(name or reference.stem, tracks, ref)
        if not trial.stages:
            raise ValueError(
                "no estimate falls within the reference's time span: are both on the same clock?"
            )
    except (FileNotFoundError, ValueError) as error:
        _fail(error)
    return ref, t_ref, poses_ref, tracks, poses, trial


def _map_shift(map_path: Optional[Path]):
    """The origin shift of the map, or zero without one."""
    import numpy as np

    shift = np.zeros(3)
    if map_path is not None:
        from dronument.map.localization_map import LocalizationMap

        shift = LocalizationMap.load(map_path).origin_shift_m
    return shift


def _read_reference(reference: Path, shift, max_gap: float):
    """The Reference, its stamps and its 4x4 poses, from a TUM file or a flight log's truth.

    A TUM file may repeat a stamp, which evo accepts: the stamps and poses for APE/RPE keep every
    row (evo's association picks among them), while the Reference of the paper's table, which
    interpolates, keeps the last row of each repeated stamp (the one evo's association takes for
    an estimate at or after that stamp). Stamps that go backwards stay an error."""
    import numpy as np

    from dronument.eval.evo import poses_of, yaw_of
    from dronument.eval.reference import Reference

    if reference.is_file() and reference.suffix.lower() in (".txt", ".tum"):
        from dronument.io.tum import read_tum_poses

        t_ref, poses_ref = read_tum_poses(reference)
        poses_ref[:, :3, 3] -= shift
        last = np.r_[np.diff(t_ref) != 0, True]
        if not last.all():
            typer.echo(
                f"reference: {int((~last).sum())} repeated stamps; the table keeps the last pose "
                "of each, APE/RPE associate all rows as evo does"
            )
        ref = Reference(
            t_ref[last], poses_ref[last, :3, 3], yaw_of(poses_ref[last]), max_gap_s=max_gap
        )
    else:
        from dronument.io.flightlog import read_flight

        flight = read_flight(reference, require=("truth",))
        ref = Reference.from_flight(flight, shift, max_gap_s=max_gap)
        t_ref = flight.truth_stamp_s
        poses_ref = poses_of(ref.p_map, q_xyzw=flight.truth_q_world_body)
    return ref, t_ref, poses_ref


def _read_tracks(estimates: list[Path]) -> dict:
    """The estimate files by stage as (times, 4 x 4 poses); two files for one stage are an
    error."""
    from dronument.eval.paper_table import read_estimate_poses, stage_name

    tracks = {}
    for path in estimates:
        key = stage_name(path)
        if key in tracks:
            raise ValueError(f"two estimates for the stage '{key}': name the files apart")
        tracks[key] = read_estimate_poses(path)
    return tracks


def _print_table(trial) -> None:
    """The paper's table, with the paper's numbers when the trial is one of the paper's."""
    from dronument.eval.paper_table import PAPER_TABLE, table_markdown

    paper = PAPER_TABLE if trial.name in PAPER_TABLE else None
    typer.echo(table_markdown([trial], paper))


def _evo_summaries(poses: dict, t_ref, poses_ref, max_diff: float, delta: float) -> dict:
    """evo's APE and RPE per stage from (times, poses), each printed with the degrees of freedom
    compared; stages without them are skipped."""
    from dronument.eval.evo import evo_pose_stats

    evo = {}
    for key, (t, P) in poses.items():
        try:
            stats = evo_pose_stats(t_ref, poses_ref, t, P, max_diff, delta)
        except ValueError as error:
            typer.echo(f"  {key}: no APE/RPE ({error})")
            continue
        evo[key] = stats
        rpe = f", RPE ({delta} m) rmse {stats['rpe_m']['rmse']:.4f} m" if stats["rpe_m"] else ""
        typer.echo(
            f"  {key} ({stats['dof']}-DoF): APE (SE(3)-aligned, {stats['pairs']} pairs) rmse "
            f"{stats['ape_m']['rmse']:.4f} m{rpe}"
        )
        if stats["dof"] == 4:
            typer.echo(
                f"  {key}: the estimate has no roll or pitch (4-DoF): its RPE is against the "
                "reference's position and heading, the reference's roll and pitch dropped"
            )
    return evo


def _write_evaluation(
    output: Path,
    trial,
    evo: dict,
    tracks: dict,
    ref,
    reference: Path,
    estimates: list[Path],
) -> None:
    """OUTPUT/metrics.json and OUTPUT/errors.png."""
    from dronument.eval.paper_table import stage_errors, write_metrics
    from dronument.eval.plotting import errors_figure

    output.mkdir(parents=True, exist_ok=True)
    write_metrics(
        output / "metrics.json",
        [trial],
        None,
        evo=evo,
        reference=str(reference),
        estimates=[str(p) for p in estimates],
    )
    errors = {k: stage_errors(*v, ref) for k, v in tracks.items()}
    fig = errors_figure(errors, ref.outages(), title=f"{trial.name}: errors against the reference")
    fig.savefig(output / "errors.png", dpi=100)
    typer.echo(f"metrics and figure written to {output.resolve()}")


@app.command()
def campaign(
    spec_file: Path = typer.Argument(
        ..., help="Campaign spec (YAML): name, kind, worlds, trials, seeds, grid."
    ),
    output: Path = typer.Option(
        ...,
        "-o",
        "--output",
        help="Folder for campaign.json, results.csv, summary.csv and campaign.png.",
    ),
    scheduler: Optional[str] = typer.Option(
        None, help="Dask scheduler address (tcp://host:8786); default: a local cluster."
    ),
    workers: int = typer.Option(2, help="Worker processes of the local cluster."),
) -> None:
    """Many seeded flights over worlds, trials and settings, in parallel through Dask; one table."""
    from dronument.eval.campaign import CampaignSpec, run_campaign

    try:
        spec = CampaignSpec.load(spec_file)
        result = run_campaign(spec, scheduler=scheduler, workers=workers, output=output)
    except (FileNotFoundError, ValueError, ImportError) as error:
        _fail(error)
    for entry in result.summary():
        typer.echo(
            "  "
            + ", ".join(
                f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in entry.items()
            )
        )
    if result.failed:
        typer.echo(f"  {len(result.failed)} run(s) failed, first: {result.failed[0]['error']}")
    typer.echo(f"{len(result.rows)} runs written to {output.resolve()}")


@app.command("real-data")
def real_data(
    logs: list[Path] = typer.Argument(
        ..., help="CARMEN logs (.log or .log.gz) with corrected poses."
    ),
    output: Path = typer.Option(
        ..., "-o", "--output", help="Folder for real_data.md, real_data.json and figures."
    ),
    split: str = typer.Option(
        "alternate", help="'alternate' scans or 'halves': one part maps, the other is localized."
    ),
    seed: int = typer.Option(
        0, help="Seed of the odometry noise, the rangefinders and the filters."
    ),
) -> None:
    """Localize real 2-D laser logs from an unknown start in maps extruded from their other half;
    errors against the logs' SLAM-corrected poses (not ground truth)."""
    import json

    from tqdm.auto import tqdm

    from dronument.eval.real_data import (
        RealLogSettings,
        localize_log,
        log_world_map,
        run_figure,
        table_markdown,
    )
    from dronument.io.carmen import read_carmen, split_scans

    try:
        settings = RealLogSettings(split=split)
        output.mkdir(parents=True, exist_ok=True)
        runs = []
        for path in tqdm(logs, desc="logs", unit="log"):
            log = read_carmen(path)
            lmap = log_world_map(log, split_scans(log, split)[1 - settings.localize_part], settings)
            run, result, flight = localize_log(
                log, settings, seed=seed, maps=(lmap, log_world_map(log, None, settings))
            )
            runs.append(run)
            run_figure(lmap, run, result, flight).savefig(output / f"{run.name}.png", dpi=90)
    except (FileNotFoundError, ValueError) as error:
        _fail(error)
    table = table_markdown(runs)
    noise = settings.odometry
    about = (
        "Real scans, localized from an unknown start in a map extruded from the log's other scans "
        f"({split} split). The reference is each log's SLAM-corrected poses, not ground truth. The "
        "logs carry no raw odometry: the odometry is made from the corrected poses (a spline "
        f"through them, timed at {settings.speed_mps} m/s and {settings.yaw_rate_rps} rad/s) with "
        f"stated noise: a {noise.scale_error:.0%} scale error, {noise.xy_per_sqrt_m} m/sqrt(m) of "
        f"position random walk, {noise.yaw_per_sqrt_m} rad/sqrt(m) and {noise.yaw_per_sqrt_rad} "
        f"rad/sqrt(rad) of heading random walk and a {noise.yaw_drift_rps} rad/s heading drift. "
        "The up and down rangefinders are simulated against the extrusion of the whole log. "
        "Errors: the fused state just after each localized scan, from the filter's start (MCL's "
        "first convergence) to the end of the log."
    )
    (output / "real_data.md").write_text(
        "# Real 2-D laser logs\n\nMade by `dronument real-data "
        + " ".join(p.name for p in logs)
        + f" -o {output.name} --split {split} --seed {seed}`.\n\n"
        + about
        + "\n\n"
        + table
        + "\n"
    )
    (output / "real_data.json").write_text(json.dumps([r.row() for r in runs], indent=2))
    typer.echo(table)
    typer.echo(f"written to {output.resolve()}")


@app.command()
def fly(
    output: Path = typer.Option(..., "-o", "--output", help="Folder to write the flight into."),
    trial: int = typer.Option(1, help="The paper's church trial 1, 2 or 3 (unless a file given)."),
    waypoints: Optional[Path] = typer.Option(
        None, help="A waypoint file instead: 'x y z [yaw]' per line (world frame, m, rad)."
    ),
    tum: Optional[Path] = typer.Option(None, help="A real flight's shape (TUM file) instead."),
    seed: int = typer.Option(0, help="Seed of the sensors' noise, the localizer and the gusts."),
    people: int = typer.Option(0, help="People walking in the nave under the flight."),
    dust: float = typer.Option(0.0, help="Probability per beam of an early return from dust."),
    gust: float = typer.Option(0.0, help="Gusts of the stack-effect wind, 1-sigma m/s (0: none)."),
    land: bool = typer.Option(True, help="Land at the end (touchdown detected), else end aloft."),
) -> None:
    """Fly a reference in the default church in closed loop: the multirotor's dynamics, every
    sensor, the full localization, the MPC tracker and the SO(3) controller, with ground truth
    kept from control; a landing with touchdown detection ends it. Writes DIR/flight.json
    (tracking and localization errors, collisions, how it ended, real-time factor), DIR/log.npz
    (every column with the references, commands, motor speeds and MPC horizons),
    DIR/records.csv and DIR/flight.png (the report)."""
    try:
        from dronument.eval.closed_loop import FlightSpec, write_flight
        from dronument.eval.closed_loop import fly as fly_spec
        from dronument.eval.experiments import church_survey_map
        from dronument.sim.world import church

        spec = FlightSpec(trial, waypoints, tum, seed, people, dust, gust, land)
        world = church()
        if waypoints is None and tum is None and trial not in (1, 2, 3):
            raise ValueError(f"trial must be 1, 2 or 3, got {trial}")
        lmap = church_survey_map(world)
        flown = fly_spec(world, lmap, spec)
    except (FileNotFoundError, ValueError) as error:
        _fail(error)
    summary = write_flight(output, flown, lmap)
    typer.echo(
        f"flew {summary['flight_s']:.1f} s ({summary['end']}): tracking RMSE "
        f"{summary['tracking_rmse_m']:.3f} m (max {summary['tracking_max_m']:.3f} m), heading RMSE "
        f"{summary['heading_rmse_deg']:.2f} deg, fused RMSE {summary['fused_rmse_m']:.3f} m, "
        f"{summary['collisions']} collision(s), {summary['realtime_factor']:.0f}x real time; "
        f"written to {output.resolve()}"
    )


@app.command("fly-campaign")
def fly_campaign(
    output: Path = typer.Option(..., "-o", "--output", help="Folder to write the campaign into."),
    flights: int = typer.Option(100, help="Seeded flights of the paper's trials (cycled)."),
    people: int = typer.Option(3, help="People walking in the nave in every flight."),
    dust: float = typer.Option(0.01, help="Probability per beam of an early return from dust."),
    gust_flights: int = typer.Option(30, help="More flights with stack-effect gusts."),
    gust: float = typer.Option(2.0, help="Their gusts, 1-sigma m/s."),
    first_seed: int = typer.Option(0, help="Seed of the first flight; the others count up."),
) -> None:
    """Fly the closed-loop campaign in the default church (every flight from takeoff to
    touchdown, people, dust and gusts seeded) and write DIR/closed_loop.json: the summary
    (worst flight's tracking RMSE, largest error, collisions, ...) and one row per flight."""
    import json

    from dronument.eval.closed_loop import CampaignSpec, run_campaign
    from dronument.eval.experiments import church_survey_map
    from dronument.sim.world import church

    if flights < 1 or gust_flights < 0:
        _fail(ValueError("flights must be >= 1 and gust_flights >= 0"))
    spec = CampaignSpec(flights, people, dust, gust_flights, gust, first_seed)
    world = church()
    out = run_campaign(world, church_survey_map(world), spec)
    out["command"] = (
        f"dronument fly-campaign -o {output} --flights {flights} --people {people} "
        f"--dust {dust} --gust-flights {gust_flights} --gust {gust} --first-seed {first_seed}"
    )
    output.mkdir(parents=True, exist_ok=True)
    (output / "closed_loop.json").write_text(json.dumps(out, indent=2) + "\n")
    s = out
    typer.echo(
        f"{s['flights']} flights + {s['gust_flights']} with gusts: worst tracking RMSE "
        f"{s['tracking_rmse_m']:.3f} m, max {s['tracking_max_m']:.3f} m, heading "
        f"{s['heading_rmse_deg']:.2f} deg, gusts {s['gust_tracking_rmse_m'] or 0:.3f} m, "
        f"{s['collisions']} collision(s); written to {output.resolve()}"
    )


@app.command("faults")
def faults(
    spec: Optional[Path] = typer.Argument(
        None, help="Fault spec (YAML); default: the one that ships with the package."
    ),
    output: Path = typer.Option(..., "-o", "--output", help="Folder to write the campaign into."),
    seeds: Optional[int] = typer.Option(None, help="Seeds per scenario (overrides the spec)."),
    nominal: Optional[int] = typer.Option(None, help="Nominal flights (overrides the spec)."),
    only: Optional[str] = typer.Option(None, help="Comma-separated scenario names to run."),
    workers: int = typer.Option(2, help="Local Dask worker processes (0: run here, in order)."),
    scheduler: Optional[str] = typer.Option(None, help="Dask scheduler address to use instead."),
) -> None:
    """Fly a fault campaign in the default church: every scenario of SPEC (a fault, its
    expected reaction and deadline) with each seed, plus fault-free flights; write
    DIR/faults.json (one row per run and the summary), DIR/timelines.json, DIR/report.png
    (state graph, a timeline per scenario) and DIR/state_graph.dot."""
    from dataclasses import replace as _replace

    from dronument.eval.faults import default_spec_path, load_spec, run_faults, write_faults

    try:
        path = spec if spec is not None else default_spec_path()
        plan_ = load_spec(path)
        if seeds is not None:
            if seeds < 1:
                raise ValueError(f"--seeds must be >= 1, got {seeds}")
            plan_ = _replace(plan_, seeds=seeds)
        if nominal is not None:
            if nominal < 0:
                raise ValueError(f"--nominal must be >= 0, got {nominal}")
            plan_ = _replace(plan_, nominal_flights=nominal)
        if only:
            names = [n.strip() for n in only.split(",") if n.strip()]
            known = {s.name for s in plan_.scenarios}
            unknown = sorted(set(names) - known)
            if unknown:
                raise ValueError(f"--only: unknown scenarios {unknown}; known: {sorted(known)}")
            plan_ = _replace(plan_, scenarios=tuple(s for s in plan_.scenarios if s.name in names))
    except (ValueError, FileNotFoundError) as error:
        _fail(error)
    rows = run_faults(plan_, workers=workers, scheduler=scheduler)
    args = [f"dronument faults {spec} -o {output}" if spec else f"dronument faults -o {output}"]
    if seeds is not None:
        args.append(f"--seeds {seeds}")
    if nominal is not None:
        args.append(f"--nominal {nominal}")
    if only:
        args.append(f"--only {only}")
    out = write_faults(output, plan_, rows, " ".join(args))
    s = out["summary"]

    def pct(value: Optional[float]) -> str:
        return "n/a" if value is None else f"{value:.0%}"

    typer.echo(
        f"{s['scenarios']} scenarios, {s['runs']} runs: detected {pct(s['detected_share'])}, "
        f"expected reaction {pct(s['correct_reaction_share'])}, {s['collisions']} collision(s), "
        f"{s['false_alarms']} false alarm(s) in {s['nominal_runs']} nominal flights, "
        f"{s['errors']} error(s); written to {output.resolve()}"
    )


def _mission_spec(spec: Optional[Path]) -> tuple[dict, str]:
    from dronument.mission.api import default_spec_path, load_spec

    path = spec if spec is not None else default_spec_path()
    return load_spec(path), str(path)


@mission_app.command("plan")
def mission_plan(
    spec: Optional[Path] = typer.Argument(
        None, help="Mission spec (YAML); default: the church mission that ships with the package."
    ),
    output: Path = typer.Option(..., "-o", "--output", help="Folder to write the plan into."),
) -> None:
    """Plan SPEC on the map (viewpoints, tour, ways, trajectory) and check it; write
    DIR/plan.json and DIR/plan.png. A plan that fails its check is refused with the reason."""
    import json

    from dronument.mission.api import mission_from_spec
    from dronument.mission.plots import plan_figure

    try:
        data, _ = _mission_spec(spec)
        mission = mission_from_spec(data)
        plan_ = mission.plan(progress=True)
    except (ValueError, FileNotFoundError) as error:
        _fail(error)
    output.mkdir(parents=True, exist_ok=True)
    summary = plan_.summary()
    summary["viewpoints"] = {k: [v.describe() for v in vs] for k, vs in plan_.viewpoints.items()}
    (output / "plan.json").write_text(json.dumps(summary, indent=2) + "\n")
    plan_figure(plan_).savefig(output / "plan.png", dpi=110)
    typer.echo(
        f"{len(plan_.objects)} objects, {plan_.shot_count} shots, tour {plan_.tour_length_m:.0f} m "
        f"(lower bound {plan_.lower_bound_s:.0f} s), planned in {plan_.planning_s:.1f} s; "
        f"written to {output.resolve()}"
    )


@mission_app.command("fly")
def mission_fly(
    spec: Optional[Path] = typer.Argument(
        None, help="Mission spec (YAML); default: the church mission that ships with the package."
    ),
    output: Path = typer.Option(..., "-o", "--output", help="Folder to write the record into."),
    seeds: Optional[int] = typer.Option(
        None, help="Flights, seeds 0..N-1 (default: the spec's, else 1)."
    ),
    people: Optional[int] = typer.Option(
        None, help="People walking the nave (default: the spec's, else 0)."
    ),
    workers: int = typer.Option(2, help="Local Dask worker processes (0: run here, in order)."),
) -> None:
    """Fly SPEC in the closed loop: one flight writes the restorer's record into DIR
    (mission.json, shots.json, shots/*.png, contact_sheet.png, plan.png, coverage.png); several
    seeds write DIR/mission.json with the worst figures and every flight's row, and the first
    seed's record into DIR/record."""
    from dronument.eval.missions import fly_one, run_missions, write_missions

    try:
        data, path = _mission_spec(spec)
        fly = data.get("fly") or {}
        n = int(seeds if seeds is not None else fly.get("seeds", 1))
        crowd = int(people if people is not None else fly.get("people", 0))
        if n < 1 or crowd < 0:
            raise ValueError("--seeds must be >= 1 and --people >= 0")
        from dronument.mission.api import mission_from_spec

        mission_from_spec(data).plan()  # refuse a bad plan here, before anything flies
    except (ValueError, FileNotFoundError) as error:
        _fail(error)
    command = f"dronument mission fly {spec or ''} -o {output} --seeds {n} --people {crowd}"
    if n == 1:
        row = fly_one(data, 0, crowd, str(output))
        if "error" in row:
            _fail(ValueError(row["error"]))
        s = row
    else:
        rows = run_missions(data, range(n), crowd, workers, record_dir=output / "record")
        s = write_missions(output, rows, " ".join(command.split()), path)
    worst = min((o["coverage"] for o in s["objects"]), default=0.0)
    typer.echo(
        f"{len(s['objects'])} objects, lowest coverage {worst:.1%}, "
        f"{s['collisions']} collision(s), "
        f"{s['unseen_space_entries']} move(s) into unseen space, flight {s['flight_s']:.0f} s "
        f"(lower bound {s['lower_bound_s']:.0f} s); written to {output.resolve()}"
    )


if __name__ == "__main__":
    app()


@app.command("error-budget")
def error_budget_command(
    output: Path = typer.Option(..., "-o", "--output", help="Folder for budget.json/.md/.png."),
    trials: str = typer.Option("1,2,3", help="Comma-separated paper trials to fly."),
    seed: int = typer.Option(0, help="Seed of the procedural church and of the error draws."),
) -> None:
    """Fly the paper's trials in the default church with each error source of a real deployment
    (lidar miscalibration, time offsets and jitter, survey registration error, moved pews, IMU
    vibration) at three sizes, one at a time and then all at once; the localizer assumes the
    nominal set-up. Writes DIR/budget.json (every case and trial), DIR/budget.md and
    DIR/budget.png."""
    import json

    from dronument.eval.error_budget import budget_figure, budget_table_markdown, error_budget
    from dronument.eval.experiments import church_survey_map
    from dronument.sim.world import ChurchParams, church

    try:
        numbers = [int(t) for t in trials.split(",") if t.strip()]
        if not numbers or any(n not in (1, 2, 3) for n in numbers):
            raise ValueError(f"--trials must name paper trials 1, 2 or 3, got {trials!r}")
    except ValueError as error:
        _fail(error)
    world = church(ChurchParams(seed=seed))
    lmap = church_survey_map(world)
    rows = error_budget(world, lmap, trials=tuple(numbers), seed=seed)
    output.mkdir(parents=True, exist_ok=True)
    command = f"dronument error-budget -o {output} --trials {trials} --seed {seed}"
    (output / "budget.json").write_text(json.dumps({"command": command, "rows": rows}, indent=1))
    table = budget_table_markdown(rows)
    (output / "budget.md").write_text(
        f"# Error budget\n\nMade by `{command}`: fused errors, means over trials {trials}.\n\n"
        + table
    )
    import matplotlib.pyplot as plt

    fig = budget_figure(rows)
    fig.savefig(output / "budget.png", dpi=100)
    plt.close(fig)
    typer.echo(table)
    typer.echo(f"written to {output.resolve()}")
