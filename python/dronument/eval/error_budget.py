# SPDX-License-Identifier: BSD-3-Clause
"""The error budget of a real deployment: error sources that the plain simulation leaves out,
as settings of the simulated flight and survey (the localizer is never told), and the
experiment that shows which of them, at what size, bring the fused error towards the paper's
real flights (0.14-0.23 m translation RMSE).

The localizer always assumes the nominal set-up: the lidar where `LocalizerSettings` mounts it,
its stamps on the IMU's clock, the survey's stations where the survey says, the building as
surveyed, the IMUs as specified."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any, Optional, Sequence

import numpy as np
from tqdm.auto import tqdm

from dronument.core.settings import Mount
from dronument.io.cloud import Cloud
from dronument.io.flight import Flight
from dronument.map.localization_map import LocalizationMap
from dronument.sim.flight import SensorConfig, WorldEffects, simulate_flight
from dronument.sim.world import World

#: The paper's fused translation RMSE on its three real flights in a church.
PAPER_RMSE_M = (0.179, 0.140, 0.230)


@dataclass(frozen=True)
class ErrorSources:
    """Error sources of a real deployment; all zero (and vibration 1) is the plain simulation.

    lidar_yaw_deg, lidar_tilt_deg, lidar_offset_m: the lidar turned about the body's z, rolled
    about its x (a tilted scan plane), and displaced along its x, away from the mount the
    localizer assumes. lidar_time_offset_s: every scan stamped this late against the IMUs' clock;
    lidar_time_jitter_s: 1-sigma random error of each scan's stamp. station_error_m,
    station_error_deg: 1-sigma registration error of each survey station (translation per axis,
    heading about the vertical). moved_m: the pews moved sideways by this much since the survey.
    vibration: the IMUs' white noise densities multiplied by this (frame vibration)."""

    lidar_yaw_deg: float = 0.0
    lidar_tilt_deg: float = 0.0
    lidar_offset_m: float = 0.0
    lidar_time_offset_s: float = 0.0
    lidar_time_jitter_s: float = 0.0
    station_error_m: float = 0.0
    station_error_deg: float = 0.0
    moved_m: float = 0.0
    vibration: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"ErrorSources.{f.name} must be a finite number, got {value!r}")
        for name in ("lidar_time_jitter_s", "station_error_m", "station_error_deg"):
            if getattr(self, name) < 0:
                raise ValueError(f"ErrorSources.{name} must be >= 0, got {getattr(self, name)}")
        if self.vibration < 1.0:
            raise ValueError(f"ErrorSources.vibration is a factor >= 1, got {self.vibration}")

    @property
    def touches_survey(self) -> bool:
        return self.station_error_m > 0 or self.station_error_deg > 0

    def sensors(self, base: SensorConfig = SensorConfig()) -> SensorConfig:
        """The sensors as mounted and built: the lidar off its nominal mount, noisier IMUs."""
        mount = base.lidar.mount
        p = np.asarray(mount.p_body_m, np.float64) + [self.lidar_offset_m, 0.0, 0.0]
        rpy = np.asarray(mount.rpy_rad, np.float64) + np.radians(
            [self.lidar_tilt_deg, 0.0, self.lidar_yaw_deg]
        )
        lidar = replace(base.lidar, mount=Mount(tuple(p.tolist()), tuple(rpy.tolist())))
        imu = replace(
            base.imu,
            gyro_noise_density=base.imu.gyro_noise_density * self.vibration,
            accel_noise_density=base.imu.accel_noise_density * self.vibration,
        )
        return replace(base, lidar=lidar, imu=imu)

    def effects(self, base: WorldEffects = WorldEffects()) -> WorldEffects:
        """The building as flown: the pews moved since the survey."""
        if self.moved_m == 0:
            return base
        return replace(base, moved_labels=("pew",), moved_offset_m=(0.0, self.moved_m, 0.0))

    def stamps(self, flight: Flight, seed: int = 0) -> Flight:
        """The flight with its scans stamped late and with jitter (the clocks the localizer
        reads); the jitter stays below 0.4 scan periods, so the stamps keep their order."""
        if self.lidar_time_offset_s == 0 and self.lidar_time_jitter_s == 0:
            return flight
        t = flight.scan_stamp_s
        period = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
        if self.lidar_time_jitter_s > 0.2 * period:
            raise ValueError(
                f"lidar_time_jitter_s {self.lidar_time_jitter_s} is more than a fifth of the "
                f"scan period ({period:.3f} s): the stamps would lose their order"
            )
        rng = np.random.default_rng(seed)
        jitter = np.clip(
            rng.normal(0.0, self.lidar_time_jitter_s, len(t)), -0.4 * period, 0.4 * period
        )
        return replace(flight, scan_stamp_s=t + self.lidar_time_offset_s + jitter)

    def survey(self, cloud: Cloud, seed: int = 0) -> Cloud:
        """The survey as registered: each station's points and origin moved by its own random
        rigid error (about the station's origin)."""
        if not self.touches_survey:
            return cloud
        if len(cloud.station) != len(cloud.points) or len(cloud.station_origins_m) == 0:
            raise ValueError("a survey's registration error needs its station indices and origins")
        rng = np.random.default_rng(seed)
        points = cloud.points.copy()
        origins = cloud.station_origins_m.copy()
        for s, origin in enumerate(cloud.station_origins_m):
            yaw = np.radians(rng.normal(0.0, self.station_error_deg))
            shift = rng.normal(0.0, self.station_error_m, 3)
            c, n = math.cos(yaw), math.sin(yaw)
            R = np.array([[c, -n, 0.0], [n, c, 0.0], [0.0, 0.0, 1.0]])
            sel = cloud.station == s
            points[sel] = (points[sel] - origin) @ R.T + origin + shift
            origins[s] = origin + shift
        return replace(cloud, points=points, station_origins_m=origins)


#: One source at a time, at sizes a real deployment sees (name, sizes, unit, label).
DEFAULT_GRID: tuple[tuple[str, tuple[float, ...], str, str], ...] = (
    ("lidar_yaw_deg", (0.5, 1.0, 2.0), "deg", "lidar yaw miscalibration"),
    ("lidar_tilt_deg", (0.5, 1.0, 2.0), "deg", "lidar tilt (scan plane) miscalibration"),
    ("lidar_offset_m", (0.02, 0.05, 0.1), "m", "lidar position miscalibration"),
    ("lidar_time_offset_s", (0.005, 0.02, 0.05), "s", "lidar stamps late against the IMU"),
    ("lidar_time_jitter_s", (0.001, 0.002, 0.005), "s", "lidar stamp jitter (1 sigma)"),
    (
        "station_error_m",
        (0.01, 0.03, 0.1),
        "m",
        "survey station registration (1 sigma; 0.1 deg per 3 cm)",
    ),
    ("moved_m", (0.1, 0.3, 0.6), "m", "pews moved since the survey"),
    ("vibration", (3.0, 10.0, 30.0), "x", "IMU noise (vibration)"),
)

#: Every source at its middle size at once.
COMBINED = ErrorSources(
    lidar_yaw_deg=1.0,
    lidar_tilt_deg=1.0,
    lidar_offset_m=0.05,
    lidar_time_offset_s=0.02,
    lidar_time_jitter_s=0.002,
    station_error_m=0.03,
    station_error_deg=0.1,
    moved_m=0.3,
    vibration=10.0,
)


def _case_map(
    world: World, lmap: LocalizationMap, sources: ErrorSources, seed: int, cache: dict
) -> LocalizationMap:
    """The nominal map, or one prepared from the survey with its registration error."""
    if not sources.touches_survey:
        return lmap
    key = (sources.station_error_m, sources.station_error_deg)
    if key not in cache:
        from dronument.eval.experiments import SURVEY_SEED
        from dronument.map.prepare import prepare_map
        from dronument.sim.survey import TlsScanner, church_stations, simulate_survey

        scanner = TlsScanner(azimuth_step_deg=0.4, elevation_step_deg=0.4)
        survey = simulate_survey(
            world, church_stations(count=4, loft=True), scanner, seed=SURVEY_SEED, progress=False
        )
        cache[key] = prepare_map([sources.survey(survey, seed)], progress=False)
    return cache[key]


def run_case(
    world: World,
    lmap: LocalizationMap,
    sources: ErrorSources,
    trials: Sequence[int] = (1, 2, 3),
    seed: int = 0,
    maps: Optional[dict] = None,
) -> dict[str, Any]:
    """The paper's trials flown with `sources` and localized from takeoff; the fused errors
    per trial and their mean. `lmap` is the nominal map (from the church's simulated survey);
    a station registration error prepares the map again from the perturbed survey."""
    from dronument.eval.experiments import FLIGHT_SEED, localize_flight
    from dronument.sim.trajectory import paper_trial

    case_map = _case_map(world, lmap, sources, seed, {} if maps is None else maps)
    per_trial = []
    for trial in trials:
        flight = simulate_flight(
            world,
            paper_trial(trial, world),
            sensors=sources.sensors(),
            effects=sources.effects(),
            seed=FLIGHT_SEED,
            name=f"trial{trial}",
        )
        run = localize_flight(case_map, sources.stamps(flight, seed + trial), f"trial{trial}")
        fused = run.metrics.stages["fused"]
        per_trial.append(
            {
                "trial": trial,
                "rmse_translation_m": fused.rmse_translation_m,
                "rmse_lateral_m": fused.rmse_lateral_m,
                "rmse_yaw_deg": fused.rmse_yaw_deg,
                "max_translation_error_m": fused.max_translation_error_m,
            }
        )
    mean = {
        k: float(np.mean([t[k] for t in per_trial]))
        for k in ("rmse_translation_m", "rmse_lateral_m", "rmse_yaw_deg", "max_translation_error_m")
    }
    return {
        "sources": {f.name: getattr(sources, f.name) for f in fields(sources)},
        **mean,
        "trials": per_trial,
    }


def error_budget(
    world: World,
    lmap: LocalizationMap,
    grid: Sequence[tuple[str, Sequence[float], str, str]] = DEFAULT_GRID,
    trials: Sequence[int] = (1, 2, 3),
    combined: Optional[ErrorSources] = COMBINED,
    seed: int = 0,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Rows: the plain simulation, then each source alone at each size, then `combined`."""
    cases: list[tuple[str, str, Optional[float], str, ErrorSources]] = [
        ("none", "plain simulation", None, "", ErrorSources())
    ]
    for name, sizes, unit, label in grid:
        for size in sizes:
            values: dict[str, float] = {name: float(size)}
            if name == "station_error_m":  # a heading error to go with it, 0.1 deg per 3 cm
                values["station_error_deg"] = float(size) / 0.03 * 0.1
            cases.append((name, label, float(size), unit, ErrorSources(**values)))
    if combined is not None:
        cases.append(("combined", "all at their middle size", None, "", combined))
    maps: dict = {}
    rows = []
    for name, label, size, unit, sources in tqdm(
        cases, desc="error budget", unit="case", disable=not progress
    ):
        row = run_case(world, lmap, sources, trials, seed, maps)
        rows.append({"source": name, "label": label, "size": size, "unit": unit, **row})
    return rows


def budget_table_markdown(rows: list[dict[str, Any]]) -> str:
    """The rows as a markdown table (means over the trials)."""
    lines = [
        "| source | size | fused RMSE [m] | lateral RMSE [m] | yaw RMSE [deg] | max error [m] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        size = "" if r["source"] in ("none", "combined") else f"{r['size']:g} {r['unit']}"
        lines.append(
            f"| {r['label']} | {size} | {r['rmse_translation_m']:.3f} | {r['rmse_lateral_m']:.3f} "
            f"| {r['rmse_yaw_deg']:.2f} | {r['max_translation_error_m']:.3f} |"
        )
    paper = ", ".join(f"{v:.3f}" for v in PAPER_RMSE_M)
    lines.append(f"| the paper's real flights | | {paper} | | 2.38-2.75 | 0.385-0.594 |")
    return "\n".join(lines) + "\n"


def budget_figure(rows: list[dict[str, Any]], title: str = ""):
    """One panel per source: the fused translation RMSE against the source's size, beside the
    plain simulation and the paper's real flights."""
    import matplotlib.pyplot as plt

    base = next(r for r in rows if r["source"] == "none")
    sources = [s for s in dict.fromkeys(r["source"] for r in rows) if s not in ("none", "combined")]
    combined = next((r for r in rows if r["source"] == "combined"), None)
    if all(sum(r["source"] == s for r in rows) == 1 for s in sources):
        return _bars_figure(rows, base, combined, title)
    cols = 4
    n = len(sources)
    fig, axes = plt.subplots(
        (n + cols - 1) // cols,
        cols,
        figsize=(13, 3.1 * ((n + cols - 1) // cols)),
        constrained_layout=True,
        sharey=True,
        squeeze=False,
    )
    # The scale ends at twice the paper's worst trial: a divergence would hide the rest.
    top = 2.0 * max(PAPER_RMSE_M)
    for ax, source in zip(axes.flat, sources):
        sel = [r for r in rows if r["source"] == source]
        sizes = [r["size"] for r in sel]
        rmse = np.array([r["rmse_translation_m"] for r in sel])
        ax.axhspan(
            min(PAPER_RMSE_M),
            max(PAPER_RMSE_M),
            color="tab:red",
            alpha=0.15,
            label="paper, real flights",
        )
        ax.axhline(base["rmse_translation_m"], color="0.4", ls="--", lw=1, label="plain simulation")
        if combined is not None:
            ax.axhline(
                combined["rmse_translation_m"],
                color="tab:purple",
                ls=":",
                lw=1.5,
                label="all sources at once",
            )
        ax.plot(sizes, np.minimum(rmse, top), "o-", c="tab:blue", label="this source")
        for size, value in zip(sizes, rmse):
            if value > top:
                ax.annotate(
                    f"off the scale: {value:.3g} m",
                    (size, top),
                    xytext=(-6, -14),
                    textcoords="offset points",
                    ha="right",
                    fontsize=8,
                    color="tab:blue",
                )
        ax.set_title(sel[0]["label"], fontsize=9)
        ax.set_xlabel(f"size [{sel[0]['unit']}]")
        ax.set_ylim(0.0, top)
        ax.grid(alpha=0.3)
    for ax in axes.flat[n:]:
        ax.axis("off")
    for ax in axes[:, 0]:
        ax.set_ylabel("fused translation RMSE [m]")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.suptitle(title or "Error budget: the fused error with each real-world error source")
    return fig


def _bars_figure(rows, base, combined, title: str):
    """One size per source: a bar each, against the plain simulation and the paper's flights."""
    import matplotlib.pyplot as plt

    single = [r for r in rows if r["source"] not in ("none", "combined")]
    labels = [f"{r['label']}, {r['size']:g} {r['unit']}" for r in single]
    values = [r["rmse_translation_m"] for r in single]
    if combined is not None:
        labels.append("all of them at once")
        values.append(combined["rmse_translation_m"])
    fig, ax = plt.subplots(figsize=(10, 0.45 * len(labels) + 1.6), constrained_layout=True)
    y = np.arange(len(labels))[::-1]
    colours = ["tab:blue"] * len(single) + (["tab:purple"] if combined is not None else [])
    ax.barh(y, values, color=colours)
    for yi, v in zip(y, values):
        ax.text(v, yi, f" {v:.3f} m", va="center", fontsize=8)
    ax.axvspan(
        min(PAPER_RMSE_M),
        max(PAPER_RMSE_M),
        color="tab:red",
        alpha=0.15,
        label="paper, real flights",
    )
    ax.axvline(base["rmse_translation_m"], color="0.3", ls="--", lw=1, label="plain simulation")
    ax.set_yticks(y, labels, fontsize=8)
    ax.set_xlabel("fused translation RMSE [m]")
    ax.set_xlim(0.0, 1.2 * max(values + list(PAPER_RMSE_M)))
    ax.grid(axis="x", alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title or "Error budget: the fused error with each real-world error source")
    return fig
