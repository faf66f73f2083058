# SPDX-License-Identifier: BSD-3-Clause
"""The main job on the embedded default world: the paper's three trials end to end.

A procedural church is surveyed by a simulated terrestrial laser scanner and prepared into a
localization map; the paper's trials are flown through the church (sensors ray-cast into the
world, never into the map) and localized by the full pipeline; each is evaluated per stage. The
output folder gets report.md (the paper's table with the paper's numbers beside ours, and the
figures), metrics.json and the PNG figures."""

from __future__ import annotations

import platform
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from dronument.eval.experiments import (
    FLIGHT_SEED,
    SURVEY_SEED,
    TAKEOFF_SIGMA,
    TrialRun,
    church_survey_map,
    first_global_fix,
    tracking_trial,
)
from dronument.eval.paper_table import (
    PAPER_TABLE,
    TrialMetrics,
    fused_nees,
    local_nees,
    table_markdown,
    write_metrics,
)
from dronument.sim.world import ChurchParams, church


@dataclass(frozen=True)
class DemoResult:
    output_dir: Path
    report: Path
    metrics: Path
    figures: tuple[Path, ...]
    trials: tuple[TrialMetrics, ...]
    realtime_factor: float


def _save(fig, path: Path, dpi: int = 100) -> Path:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def run(
    output_dir: Path,
    seed: int = 0,
    trials: tuple[int, ...] = (1, 2, 3),
    global_start: bool = True,
    progress: bool = True,
    error_budget: bool = True,
) -> DemoResult:
    """Run the demo into `output_dir` (created); `seed` is the procedural church's. With
    `error_budget`, the first trial is flown again with each real-world error source at a
    typical size (`dronument.eval.error_budget`; `dronument error-budget` runs every size on
    every trial)."""
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    steps = tqdm(
        total=2 + len(trials) + int(global_start) + int(error_budget),
        desc="demo",
        unit="step",
        disable=not progress,
    )
    params, world, lmap, map_s = _map_step(seed, steps)
    runs, figures = _tracking_trials(world, lmap, trials, output_dir, steps)
    global_info: dict[str, Any] = {}
    if global_start:
        global_info, figure = _global_start_trial(world, lmap, trials[0], output_dir, steps)
        figures.append(figure)
    budget: list[dict[str, Any]] = []
    if error_budget:
        budget, figure = _error_budget_step(world, lmap, trials[0], output_dir, steps)
        figures.append(figure)
    steps.set_postfix_str("figures and report")
    figures = [_paths_figure(lmap, runs, output_dir), *figures, *_nees_figures(runs, output_dir)]
    flight_s = sum(r.flight.duration_s for r in runs.values())
    localize_s = sum(r.localize_s for r in runs.values())
    realtime_factor = flight_s / localize_s
    metrics = [r.metrics for r in runs.values()]
    setup = _setup(params, lmap, map_s, localize_s, flight_s)
    metrics_path, report = _write_metrics_and_report(
        output_dir, metrics, runs, realtime_factor, setup, global_info, figures, budget
    )
    steps.update()
    steps.close()
    return DemoResult(
        output_dir, report, metrics_path, tuple(figures), tuple(metrics), realtime_factor
    )


def _map_step(seed: int, steps):
    """The church, its simulated survey and the map prepared from it; and the time it took."""
    steps.set_postfix_str("church, survey and map")
    t0 = time.perf_counter()
    params = ChurchParams(seed=seed)
    world = church(params)
    lmap = church_survey_map(world)
    map_s = time.perf_counter() - t0
    steps.update()
    return params, world, lmap, map_s


def _tracking_trials(
    world, lmap, trials: tuple[int, ...], output_dir: Path, steps
) -> tuple[dict[str, TrialRun], list[Path]]:
    """The trials tracked from their takeoff poses, each with its pipeline figure."""
    from dronument.eval.plotting import pipeline_figure

    runs: dict[str, TrialRun] = {}
    figures: list[Path] = []
    for n in trials:
        steps.set_postfix_str(f"trial {n}")
        run_ = tracking_trial(world, lmap, n)
        runs[f"trial{n}"] = run_
        figures.append(
            _save(
                pipeline_figure(
                    lmap.octree,
                    run_.result,
                    run_.reference,
                    title=f"Trial {n}: every stage against the ground truth (world != map)",
                ),
                output_dir / f"trial{n}.png",
            )
        )
        steps.update()
    return runs, figures


def _global_start_trial(
    world, lmap, trial: int, output_dir: Path, steps
) -> tuple[dict[str, Any], Path]:
    """The trial again from an unknown start: its summary and its figure."""
    from dronument.eval.plotting import pipeline_figure

    steps.set_postfix_str("trial 1 from an unknown start")
    g = tracking_trial(world, lmap, trial, start="global")
    fix_s = first_global_fix(g)
    global_info = {
        "trial": g.metrics.name,
        "held_within_0.3_m_after_s": fix_s,
        "stages_after_fix": _stages_after_fix(g, fix_s),
        "stages_whole_flight": {k: asdict(v) for k, v in g.metrics.stages.items()},
        "realtime_factor": g.realtime_factor,
    }
    figure = _save(
        pipeline_figure(
            lmap.octree,
            g.result,
            g.reference,
            title=f"Trial {trial} from an unknown start (global MCL first)",
        ),
        output_dir / "global_start.png",
    )
    steps.update()
    return global_info, figure


def _error_budget_step(world, lmap, trial: int, output_dir: Path, steps):
    """Trial `trial` with each error source at its middle size, and with all of them."""
    from dronument.eval.error_budget import DEFAULT_GRID, budget_figure, error_budget

    steps.set_postfix_str("error budget")
    grid = tuple(
        (name, (sizes[len(sizes) // 2],), unit, label) for name, sizes, unit, label in DEFAULT_GRID
    )
    rows = error_budget(world, lmap, grid, trials=(trial,), progress=False)
    fig = budget_figure(rows, f"Error budget, trial {trial}: one real-world error source at a time")
    path = _save(fig, output_dir / "error_budget.png")
    steps.update()
    return rows, path


def _stages_after_fix(g: TrialRun, fix_s: float | None) -> dict[str, Any]:
    """Each stage's metrics from the first global fix on (none without a fix)."""
    if fix_s is None:
        return {}
    from dronument.eval.paper_table import evaluate_tracks, stage_tracks

    t_fix = g.flight.scan_stamp_s[0] + fix_s
    tracks = {k: tuple(a[v[0] >= t_fix] for a in v) for k, v in stage_tracks(g.result).items()}
    return {
        k: asdict(v) for k, v in evaluate_tracks(g.metrics.name, tracks, g.reference).stages.items()
    }


def _paths_figure(lmap, runs: dict[str, TrialRun], output_dir: Path) -> Path:
    """The flown paths over the map's top view."""
    from dronument.eval.plotting import trials_overview

    paths = {name.replace("trial", "trial "): r.reference.p_map for name, r in runs.items()}
    return _save(trials_overview(lmap.octree, paths), output_dir / "paths.png")


def _nees_figures(runs: dict[str, TrialRun], output_dir: Path) -> list[Path]:
    """NEES of the fused state and of the accepted ICP results."""
    from dronument.eval.plotting import nees_figure

    fused = _save(
        nees_figure(
            {n: fused_nees(r.result, r.reference) for n, r in runs.items()},
            dof=4,
            title="Fused state (x, y, z, yaw): NEES against the ground truth",
        ),
        output_dir / "nees_fused.png",
    )
    local = _save(
        nees_figure(
            {n: local_nees(r.result, r.reference) for n, r in runs.items()},
            dof=3,
            title="Local refinement (ICP x, y, yaw): NEES of the accepted results",
        ),
        output_dir / "nees_local.png",
    )
    return [fused, local]


def _setup(params: ChurchParams, lmap, map_s: float, localize_s: float, flight_s: float) -> dict:
    """The set-up recorded in metrics.json and quoted by the report."""
    return {
        "world": asdict(params),
        "map_points": int(len(lmap.points_m)),
        "map_granularity_m": lmap.granularity_m,
        "map_build_s": round(map_s, 2),
        "survey_seed": SURVEY_SEED,
        "flight_seed": FLIGHT_SEED,
        "localizer_seed": 0,
        "takeoff_sigma": list(TAKEOFF_SIGMA),
        "machine": platform.machine(),
        "localize_s": localize_s,
        "flight_s": flight_s,
    }


def _write_metrics_and_report(
    output_dir: Path,
    metrics: list[TrialMetrics],
    runs: dict[str, TrialRun],
    realtime_factor: float,
    setup: dict,
    global_info: dict,
    figures: list[Path],
    budget: list[dict[str, Any]],
) -> tuple[Path, Path]:
    """OUTPUT_DIR/metrics.json and OUTPUT_DIR/report.md."""
    metrics_path = write_metrics(
        output_dir / "metrics.json",
        metrics,
        realtime_factor,
        setup=setup,
        global_start=global_info,
        paper=PAPER_TABLE,
        error_budget=budget,
    )
    report = output_dir / "report.md"
    report.write_text(
        _report(metrics, runs, realtime_factor, setup, global_info, figures, output_dir, budget)
    )
    return metrics_path, report


def _report(
    metrics: list[TrialMetrics],
    runs: dict[str, TrialRun],
    realtime_factor: float,
    setup: dict,
    global_info: dict,
    figures: list[Path],
    output_dir: Path,
    budget: list[dict[str, Any]],
) -> str:
    lines = [
        *_intro_lines(setup),
        *_table_lines(metrics),
        *_speed_lines(runs, realtime_factor, setup),
        *_figure_lines(figures, output_dir),
        *_global_start_lines(global_info),
        *_budget_lines(budget),
        *_REPRODUCE_LINES,
    ]
    return "\n".join(lines)


def _intro_lines(setup: dict) -> list[str]:
    """The title, what is simulated and how the trials start."""
    return [
        "# Dronument: the paper's three trials in the default church",
        "",
        "Simulated flights: the sensors are ray-cast into the procedural church, and the localizer "
        "flies with a map prepared from a simulated terrestrial laser survey of it (4 nave "
        f"stations and the loft, 0.4-degree steps; {setup['map_points']:,} map points, "
        f"{setup['map_granularity_m']} m voxels). The world is not the map. The ground truth is "
        "the simulator's exact pose at 100 Hz. The paper's numbers come from real flights in the "
        "church of St. Mary Magdalene in Chlumin, against a Leica multi-station reference at 5 Hz.",
        "",
        f"Each trial starts from its takeoff pose, known within {TAKEOFF_SIGMA[0]} m horizontally, "
        f"{TAKEOFF_SIGMA[2]} m vertically and {np.degrees(TAKEOFF_SIGMA[3]):.1f} deg of heading. "
        "Errors count over the whole flight, takeoff included: 3-D translation, and absolute yaw.",
        "",
    ]


def _table_lines(metrics: list[TrialMetrics]) -> list[str]:
    """The paper's table, ours beside the paper's, and the range of the fused RMSE."""
    lines = [
        "## The paper's table",
        "",
        "Ours, with the paper's own numbers in parentheses (the paper reports the fused state). "
        "Global: converged MCL estimates; local: accepted scan-bundle ICP results with the "
        "vertical estimate's z; fused: the Kalman filter's state at 100 Hz.",
        "",
        table_markdown(metrics, PAPER_TABLE),
        "",
    ]
    fused = [m.stages["fused"] for m in metrics if "fused" in m.stages]
    if fused:
        lines += [
            f"Fused RMSE over the trials: {min(f.rmse_translation_m for f in fused):.3f}-"
            f"{max(f.rmse_translation_m for f in fused):.3f} m and "
            f"{min(f.rmse_yaw_deg for f in fused):.2f}-{max(f.rmse_yaw_deg for f in fused):.2f} "
            "deg; the paper's 0.140-0.230 m and 2.38-2.75 deg.",
            "",
        ]
    return lines


def _speed_lines(runs: dict[str, TrialRun], realtime_factor: float, setup: dict) -> list[str]:
    """Localization and map speed, and per trial the ICP acceptance and fused error split."""
    lines = [
        f"Localization speed: {realtime_factor:.0f}x real time on one core "
        f"({setup['flight_s']:.1f} s of flight in {setup['localize_s']:.2f} s; the per-map set-up "
        f"is not counted). Map preparation: {setup['map_build_s']} s.",
        "",
        "| trial | ICP accepted | fused samples | lateral RMSE [m] | vertical RMSE [m] |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, r in runs.items():
        f = r.metrics.stages.get("fused")
        if f is not None:
            lines.append(
                f"| {name} | {r.metrics.extra['local_accepted_share']:.0%} | {f.samples} | "
                f"{f.rmse_lateral_m:.3f} | {f.rmse_vertical_m:.3f} |"
            )
    return lines


_CAPTIONS = {
    "paths.png": "The three flown paths over the map's top view.",
    "global_start.png": "Trial 1 again, from an unknown start: MCL must first find the vehicle.",
    "nees_fused.png": "Consistency of the fused state: NEES (4 DoF) against the chi-square band.",
    "nees_local.png": "Consistency of the ICP covariance: NEES (3 DoF) of the accepted results.",
    "error_budget.png": "Error budget: the fused error of trial 1 with each real-world error "
    "source alone (blue) and all at once (purple), beside the plain simulation (dashed) and the "
    "paper's real flights (red).",
}


def _budget_lines(budget: list[dict[str, Any]]) -> list[str]:
    """The error budget's table and what it says."""
    if not budget:
        return []
    from dronument.eval.error_budget import budget_table_markdown

    trial = budget[0]["trials"][0]["trial"]
    ranked = sorted(
        (r for r in budget if r["source"] not in ("none", "combined")),
        key=lambda r: -r["rmse_translation_m"],
    )
    combined = next((r for r in budget if r["source"] == "combined"), None)
    lines = [
        "",
        "## Error budget",
        "",
        f"Trial {trial} flown again with one error source of a real deployment at a typical "
        "size; the localizer assumes the nominal set-up throughout (see "
        "`dronument.eval.error_budget`; `dronument error-budget -o DIR` runs three sizes of each "
        "on every trial). Fused errors:",
        "",
        budget_table_markdown(budget),
        f"Largest alone: {ranked[0]['label']} ({ranked[0]['rmse_translation_m']:.3f} m)"
        + (
            f"; all at once: {combined['rmse_translation_m']:.3f} m, against the paper's "
            "0.140-0.230 m on its real flights."
            if combined
            else "."
        ),
        "",
    ]
    return lines


def _figure_lines(figures: list[Path], output_dir: Path) -> list[str]:
    """Every figure with its caption (a trial's figure: the paper's figure of the stages)."""
    lines = ["", "## Figures", ""]
    for path in figures:
        caption = _CAPTIONS.get(
            path.name,
            f"{path.stem.replace('trial', 'Trial ')}: x, y, z and heading over time "
            "for the ground truth, global, local and fused estimates (the paper's figure); "
            "the path from above; the fused error inside its 3-sigma band.",
        )
        lines += [f"![{path.stem}]({path.relative_to(output_dir)})", "", caption, ""]
    return lines


def _global_start_lines(global_info: dict) -> list[str]:
    """When the fused state settled from an unknown start, and its errors from then on."""
    if not global_info:
        return []
    held = global_info["held_within_0.3_m_after_s"]
    if held is None:
        return [
            "## From an unknown start",
            "",
            "From an unknown start the fused state did not settle within 0.3 m of the truth by "
            "the end.",
            "",
        ]
    after = global_info["stages_after_fix"].get("fused", {})
    return [
        "## From an unknown start",
        "",
        "From an unknown start the fused state stays within 0.3 m of the truth from "
        f"{held:.1f} s after the first scan; from then on its RMSE is "
        f"{after.get('rmse_translation_m', float('nan')):.3f} m and "
        f"{after.get('rmse_yaw_deg', float('nan')):.2f} deg (max "
        f"{after.get('max_translation_error_m', float('nan')):.3f} m).",
        "",
    ]


_REPRODUCE_LINES = (
    "## Reproduce",
    "",
    "```",
    "dronument demo -o DIR",
    "```",
    "",
    "The same numbers are asserted by `tests/python/test_pipeline.py` (same world, seeds and "
    "settings).",
    "",
)
