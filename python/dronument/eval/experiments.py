# SPDX-License-Identifier: BSD-3-Clause
"""The standard experiments, one function each, shared by the demo, the campaigns, the tests and
the benchmarks, so that every report quotes the numbers the tests check.

- :func:`church_survey_map`: a procedural church, surveyed by a simulated TLS (4 nave stations
  plus the loft, 0.4 degree steps) and prepared into a localization map: world != map.
- :func:`tracking_trial`: one of the paper's trials flown in the world and localized by the full
  pipeline from the takeoff pose, evaluated per stage.
- :func:`global_start_trial`: a short flight from a uniform random start in the map's flight
  space, localized by MCL from an unknown start; success when it has converged to the truth
  within a time limit.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Optional, Union

import numpy as np

from dronument.eval.paper_table import TrialMetrics, evaluate_result
from dronument.eval.reference import Reference, truth_in_map
from dronument.io.flight import Flight
from dronument.localization.mcl import GlobalLocalizer, flight_space
from dronument.localization.pipeline import Localizer, PipelineResult
from dronument.localization.settings import LocalizerSettings, PipelineSettings
from dronument.localization.status import FusedStatus, LocalStatus, MclStatus
from dronument.map.localization_map import LocalizationMap
from dronument.sim.flight import SensorConfig, WorldEffects, simulate_flight
from dronument.sim.world import World

#: Known takeoff pose uncertainty (x, y, z, yaw; m and rad) of a tracking start.
TAKEOFF_SIGMA = (0.1, 0.1, 0.05, 0.03)
FLIGHT_SEED = 3
SURVEY_SEED = 1


def church_survey_map(
    world: World,
    stations: int = 4,
    loft: bool = True,
    step_deg: float = 0.4,
    seed: int = SURVEY_SEED,
    progress: bool = False,
) -> LocalizationMap:
    """The localization map of a world from its simulated TLS survey (never the world itself)."""
    from dronument.map.prepare import prepare_map
    from dronument.sim.survey import TlsScanner, church_stations, simulate_survey

    scanner = TlsScanner(azimuth_step_deg=step_deg, elevation_step_deg=step_deg)
    survey = simulate_survey(
        world, church_stations(count=stations, loft=loft), scanner, seed=seed, progress=progress
    )
    return prepare_map([survey], progress=progress)


@dataclass
class TrialRun:
    """A localized flight: the flight, every stage's output, the reference and the metrics."""

    flight: Flight
    result: PipelineResult
    reference: Reference
    metrics: TrialMetrics
    localize_s: float  #: wall time of the localization (the per-map set-up excluded)
    setup_s: float  #: wall time of the localizer's per-map set-up

    @property
    def realtime_factor(self) -> float:
        return self.flight.duration_s / self.localize_s


def localize_flight(
    lmap: LocalizationMap,
    flight: Flight,
    name: str = "flight",
    settings: Union[PipelineSettings, dict[str, Any], None] = None,
    global_settings: Union[LocalizerSettings, dict[str, Any], None] = None,
    start: str = "takeoff",
    seed: int = 0,
    progress: bool = False,
) -> TrialRun:
    """Localize a flight with the full pipeline and evaluate it against its ground truth.
    `start`: "takeoff" (the true first pose, within TAKEOFF_SIGMA) or "global" (unknown)."""
    if start not in ("takeoff", "global"):
        raise ValueError(f"start must be 'takeoff' or 'global', got {start!r}")
    reference = Reference.from_flight(flight, lmap.origin_shift_m)
    t0 = time.perf_counter()
    localizer = Localizer(lmap, settings, global_settings, seed=seed)
    setup_s = time.perf_counter() - t0
    if start == "takeoff":
        localizer.set_initial_pose(reference.p_map[0], reference.yaw_rad[0], TAKEOFF_SIGMA)
    t0 = time.perf_counter()
    result = localizer.run(flight, progress=progress)
    localize_s = time.perf_counter() - t0
    metrics = evaluate_result(name, result, reference)
    metrics.extra.update(
        {
            "start": start,
            "local_accepted_share": float(np.mean(result.local.status == LocalStatus.OK))
            if len(result.local)
            else 0.0,
        }
    )
    return TrialRun(flight, result, reference, metrics, localize_s, setup_s)


def tracking_trial(
    world: World,
    lmap: LocalizationMap,
    trial: int,
    flight_seed: int = FLIGHT_SEED,
    localizer_seed: int = 0,
    start: str = "takeoff",
    settings: Union[PipelineSettings, dict[str, Any], None] = None,
    global_settings: Union[LocalizerSettings, dict[str, Any], None] = None,
    sensors: SensorConfig = SensorConfig(),
    effects: WorldEffects = WorldEffects(),
    progress: bool = False,
) -> TrialRun:
    """The paper's trial `trial` flown in `world` and localized in `lmap`."""
    from dronument.sim.trajectory import paper_trial

    flight = simulate_flight(
        world,
        paper_trial(trial, world),
        sensors=sensors,
        effects=effects,
        seed=flight_seed,
        name=f"trial{trial}",
    )
    return localize_flight(
        lmap, flight, f"trial{trial}", settings, global_settings, start, localizer_seed, progress
    )


def random_start_trajectory(
    world: World, lmap: LocalizationMap, rng: np.random.Generator, end_hover_s: float = 3.0
):
    """A short flight from a uniform start in the map's flight space: hover 1 s, move 1-2.5 m
    while turning up to 45 degrees, hover `end_hover_s`; collision-free in the world, at least
    3 s longer than the final hover."""
    from dronument.sim.trajectory import collisions, plan

    space = flight_space(lmap, clearance_m=0.5, min_height_m=0.5, max_height_m=6.0)
    for _ in range(1000):
        p0 = space[rng.integers(len(space))]
        yaw0 = rng.uniform(-np.pi, np.pi)
        step = rng.normal(size=3)
        step[2] *= 0.2
        step *= rng.uniform(1.0, 2.5) / np.linalg.norm(step)
        traj = plan(
            np.array([p0, p0 + step]),
            0.5,
            hover_s=[1.0, end_hover_s],
            yaw_rad=[yaw0, yaw0 + rng.uniform(-0.8, 0.8)],
        )
        if len(collisions(world, traj)) == 0 and traj.duration_s >= end_hover_s + 3.0:
            return traj
    raise ValueError(
        "no collision-free random flight found in 1000 draws: is the map's flight space inside the "
        "world?"
    )


def global_start_trial(
    world: World,
    lmap: LocalizationMap,
    seed: int,
    settings: Union[LocalizerSettings, dict[str, Any], None] = None,
    after_s: float = 5.0,
    max_error_m: float = 0.3,
    max_yaw_error_deg: float = 5.0,
    end_hover_s: float = 3.0,
    wrong_m: float = 1.0,
) -> dict[str, Any]:
    """MCL from an unknown start on a random short flight (seed `seed` for the start, the sensors
    and the filter; the flight ends with an `end_hover_s` hover). Success: `after_s` after the
    first scan the estimate is within `max_error_m` and `max_yaw_error_deg` of the truth. Also
    counted: estimates reported converged while more than `wrong_m` off (confidently wrong),
    the longest such stretch, and the ambiguous estimates."""
    rng = np.random.default_rng(seed)
    flight = simulate_flight(
        world, random_start_trajectory(world, lmap, rng, end_hover_s), seed=seed
    )
    t0 = time.perf_counter()
    track = GlobalLocalizer(lmap, settings, seed=seed).run(flight, progress=False)
    seconds = time.perf_counter() - t0
    _, dp, dyaw = Reference.from_flight(flight, lmap.origin_shift_m).errors(
        track.t_s, track.p_map, track.yaw_rad
    )
    err, yaw_err = np.linalg.norm(dp, axis=1), np.abs(dyaw)
    k = min(int(np.searchsorted(track.t_s, track.t_s[0] + after_s)), len(track) - 1)
    converged = np.flatnonzero(track.status == MclStatus.CONVERGED)
    wrong = (track.status == MclStatus.CONVERGED) & (err > wrong_m)
    return {
        "seed": int(seed),
        "converged_wrong": int(wrong.sum()),
        "converged_wrong_s": longest_run_s(track.t_s, wrong),
        "ambiguous": int((track.status == MclStatus.AMBIGUOUS).sum()),
        "success": bool(err[k] < max_error_m and yaw_err[k] < np.radians(max_yaw_error_deg)),
        "error_m": float(err[k]),
        "yaw_error_deg": float(np.degrees(yaw_err[k])),
        "converged_after_s": float(track.t_s[converged[0]] - track.t_s[0])
        if len(converged)
        else None,
        "realtime_factor": flight.duration_s / seconds,
    }


def kidnap_trial(
    world: World,
    lmap: LocalizationMap,
    seed: int,
    settings: Union[PipelineSettings, dict[str, Any], None] = None,
    global_settings: Union[LocalizerSettings, dict[str, Any], None] = None,
    before_hover_s: float = 6.0,
    after_hover_s: float = 15.0,
    max_error_m: float = 0.3,
    wrong_m: float = 1.0,
) -> dict[str, Any]:
    """The full pipeline tracks the vehicle from a known start over one random short flight
    (ending in a `before_hover_s` hover); then the vehicle is carried, unseen by its sensors, to
    the start of another (ending in an `after_hover_s` hover), flown by the same IMUs (the same
    turn-on biases; seed `seed` for both starts, the sensors and the filters).

    Returned: how far it was carried; the fused error just before; after the kidnap, when the
    fused status first stops claiming a fix (`flagged_after_s`: neither local nor global), when
    the fused state is back within `max_error_m` with a local fix for good
    (`recovered_after_s`, None if never), and the longest stretch of fused estimates that claim a
    fix while more than `wrong_m` off (`wrong_claimed_s`; the moments right after the kidnap,
    before anything could notice, count too)."""
    rng = np.random.default_rng(seed)
    first = simulate_flight(
        world, random_start_trajectory(world, lmap, rng, before_hover_s), seed=seed
    )
    second_path = random_start_trajectory(world, lmap, rng, after_hover_s)
    kidnap_s = first.truth_stamp_s[-1] + 0.01
    second = simulate_flight(world, second_path, seed=seed).delayed(kidnap_s)
    t_ref, p_ref, yaw_ref = (
        np.concatenate(parts)
        for parts in zip(
            truth_in_map(first, lmap.origin_shift_m), truth_in_map(second, lmap.origin_shift_m)
        )
    )
    # Truth at 100 Hz: the kidnap is the one gap it has, where nothing is judged.
    reference = Reference(t_ref, p_ref, yaw_ref, max_gap_s=0.015)
    loc = Localizer(lmap, settings, global_settings, seed=seed)
    loc.set_initial_pose(p_ref[0], float(yaw_ref[0]))  # the known start
    t0 = time.perf_counter()
    loc.run(first, progress=False)
    loc.run(second, progress=False)
    seconds = time.perf_counter() - t0
    fused = loc.result().fused
    valid, dp, _ = reference.errors(fused.t_s, fused.p_map, fused.yaw_rad)
    err = np.where(valid, np.linalg.norm(dp[:, :2], axis=1), np.nan)
    claimed = np.isin(fused.status, [FusedStatus.LOCAL, FusedStatus.GLOBAL])
    before, after = fused.t_s < kidnap_s, fused.t_s >= kidnap_s
    t_after = fused.t_s[after] - kidnap_s
    flagged = np.flatnonzero(~claimed[after])
    fine = (err[after] < max_error_m) & (fused.status[after] == FusedStatus.LOCAL)
    wrong = claimed[after] & (err[after] > wrong_m)
    return {
        "seed": int(seed),
        "carried_m": float(
            np.linalg.norm(second.truth_p_world[0, :2] - first.truth_p_world[-1, :2])
        ),
        "error_before_m": float(err[before][-1]) if before.any() else None,
        "flagged_after_s": float(t_after[flagged[0]]) if len(flagged) else None,
        "recovered_after_s": settled_after_s(t_after, fine),
        "wrong_claimed_s": longest_run_s(t_after, wrong),
        "realtime_factor": (first.duration_s + second.duration_s) / seconds,
    }


def longest_run_s(t_s: np.ndarray, mask: np.ndarray) -> float:
    """Seconds of the longest stretch of consecutive rows where `mask` holds (0 when none)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return max((float(t_s[b - 1] - t_s[a]) for a, b in zip(edges[::2], edges[1::2])), default=0.0)


def settled_after_s(t_s: np.ndarray, fine: np.ndarray) -> Optional[float]:
    """`t_s` of the first row from which `fine` holds to the end (0 when it always holds, None
    when the last row is not fine)."""
    not_fine = np.flatnonzero(~np.asarray(fine, bool))
    if not len(not_fine):
        return 0.0
    k = not_fine[-1] + 1
    return float(t_s[k]) if k < len(t_s) else None


def success_rate(rows: list[dict[str, Any]]) -> float:
    """Share of successful global starts."""
    if not rows:
        raise ValueError("no global-start runs to summarize")
    return float(np.mean([r["success"] for r in rows]))


def first_global_fix(run: TrialRun, max_error_m: float = 0.3) -> Optional[float]:
    """Seconds from the first scan until the fused state stays within `max_error_m` of the truth
    for the rest of the flight (None if it never does)."""
    fused = run.result.fused
    valid, p_ref, _ = run.reference.at(fused.t_s)
    bad = (
        (~valid)
        | (np.linalg.norm(fused.p_map - p_ref, axis=1) > max_error_m)
        | (fused.status == FusedStatus.UNINITIALIZED)
    )
    if bad[-1]:
        return None
    last_bad = np.flatnonzero(bad)
    k = last_bad[-1] + 1 if len(last_bad) else 0
    return float(fused.t_s[k] - run.flight.scan_stamp_s[0])
