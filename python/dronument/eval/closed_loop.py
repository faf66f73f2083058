# SPDX-License-Identifier: BSD-3-Clause
"""Closed-loop flights in the church as experiments: the references a user flies (a paper
trial, a waypoint file, a recorded path, each ending in a landing), seeded people and dust,
the report figure, and the campaign over many seeds whose summary is the closed loop's
figure of merit (tracking of the true pose against the desired one, collisions, the
localization in the loop)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
from numpy.typing import NDArray

from dronument.control.loop import ClosedLoop, ClosedLoopResult
from dronument.control.references import check_reference, concatenate, landing, reverse
from dronument.map.localization_map import LocalizationMap, octree_of
from dronument.sim.dynamics import WindField
from dronument.sim.flight import WorldEffects
from dronument.sim.trajectory import FlightTrajectory, paper_trial, plan, replay_tum
from dronument.sim.world import World

FloatArray = NDArray[np.float64]

#: People keep this far (m, on the floor plan) from where the vehicle takes off and lands.
PEOPLE_CLEARANCE_M = 1.5


def in_map_frame(trajectory: FlightTrajectory, lmap: LocalizationMap) -> FlightTrajectory:
    """A world-frame trajectory in the prepared map's frame (the frame the loop flies in)."""
    shift = np.asarray(lmap.origin_shift_m, np.float64)
    t = trajectory
    return FlightTrajectory(t.t_s, t.p_world - shift, t.v_world, t.a_world, t.yaw_rad, t.level)


def with_landing(reference: FlightTrajectory, lmap: LocalizationMap) -> FlightTrajectory:
    """`reference` (map frame) followed by a landing where it ends, when it ends aloft. When the
    map does not know the column below that end to be free, it flies back along itself and
    lands at its start instead (the way it came is known free)."""
    end = reference.p_world[-1]
    floor_z = lmap.ground_z(float(end[0]), float(end[1]))
    if end[2] <= floor_z + 0.5:
        return reference
    down = landing(end, floor_z, yaw_rad=float(reference.yaw_rad[-1]))
    try:
        check_reference(down, octree_of(lmap))
        return concatenate(reference, down)
    except ValueError:
        back = reverse(reference)
        # Back to above the start; a takeoff from the floor there is left out (the landing
        # replaces its reverse).
        xy = back.p_world[-1, :2]
        over = np.linalg.norm(back.p_world[:, :2] - xy, axis=1) < 0.01
        k = len(over) - 1
        while k > 0 and over[k - 1]:
            k -= 1
        k = max(k, 1) + int(np.argmax(back.p_world[max(k, 1) :, 2]))
        back = FlightTrajectory(
            back.t_s[: k + 1],
            back.p_world[: k + 1],
            back.v_world[: k + 1],
            back.a_world[: k + 1],
            back.yaw_rad[: k + 1],
            back.level,
        )
        top = back.p_world[-1]
        home = lmap.ground_z(float(top[0]), float(top[1]))
        return concatenate(reference, back, landing(top, home, yaw_rad=float(back.yaw_rad[-1])))


def waypoint_reference(
    path: Path, speed_mps: float = 0.8, hover_s: float = 1.0
) -> FlightTrajectory:
    """A waypoint file ('x y z [yaw]' per line, world frame, m and rad; '#' comments) planned
    at `speed_mps` with a hover at every waypoint."""
    if not path.is_file():
        raise FileNotFoundError(f"no waypoint file at '{path}'")
    try:
        rows = np.loadtxt(path, ndmin=2, comments="#")
    except ValueError as error:
        raise ValueError(f"'{path}' is not a waypoint file: {error}") from None
    if rows.ndim != 2 or rows.shape[1] not in (3, 4) or len(rows) < 2:
        raise ValueError(f"'{path}' must hold two or more 'x y z [yaw]' lines")
    if not np.isfinite(rows).all():
        raise ValueError(f"'{path}' holds a NaN or infinite coordinate")
    yaw = rows[:, 3] if rows.shape[1] == 4 else 0.0
    return plan(rows[:, :3], speed_mps, hover_s=hover_s, yaw_rad=yaw)


def nave_walkers(
    people: int,
    seed: int,
    keep_clear_xy: Sequence[Sequence[float]] = (),
    clearance_m: float = PEOPLE_CLEARANCE_M,
) -> tuple[tuple[float, ...], ...]:
    """`people` walking back and forth along the church's nave (rows as
    WorldEffects takes them: from, to, speed, radius, height), drawn from `seed`; no walk passes
    within `clearance_m` of a point of `keep_clear_xy` (the takeoff and landing spots, world
    frame), as people keep clear of a vehicle on the ground."""
    if people < 0:
        raise ValueError(f"people must be >= 0, got {people}")
    rng = np.random.default_rng([seed, 17])
    spots = np.asarray(keep_clear_xy, np.float64).reshape(-1, 2)
    rows: list[tuple[float, ...]] = []
    while len(rows) < people:
        y = rng.uniform(-4.3, 4.3)  # inside the nave's 10 m, off its pillars
        x0, x1 = np.sort(rng.uniform(3.0, 28.0, 2))
        if x1 - x0 < 4.0:
            continue
        a, b = np.array([x0, y]), np.array([x1, y])
        if len(spots) and _segment_distance(spots, a, b).min() < clearance_m:
            continue
        speed, height = rng.uniform(0.8, 1.4), rng.uniform(1.55, 1.9)
        rows.append((x0, y, 0.0, x1, y, 0.0, speed, 0.25, height))
    return tuple(rows)


def _segment_distance(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    d = b - a
    s = np.clip((points - a) @ d / max(float(d @ d), 1e-12), 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * d), axis=1)


@dataclass(frozen=True)
class FlightSpec:
    """One closed-loop flight in the church: the reference (a paper trial, else a waypoint file
    or a TUM path), seeded people and dust, stack-effect gusts (1-sigma m/s), and a landing at
    the end."""

    trial: int = 1
    waypoints: Optional[Path] = None
    tum: Optional[Path] = None
    seed: int = 0
    people: int = 0
    dust: float = 0.0
    gust_mps: float = 0.0
    land: bool = True

    def reference_world(self, world: World) -> FlightTrajectory:
        if self.waypoints is not None:
            return waypoint_reference(Path(self.waypoints))
        if self.tum is not None:
            return replay_tum(Path(self.tum), world)
        return paper_trial(self.trial, world)

    def inputs(
        self, world: World, lmap: LocalizationMap
    ) -> tuple[FlightTrajectory, WorldEffects, Optional[WindField]]:
        """The reference in the map frame, the people and dust, the wind."""
        reference = in_map_frame(self.reference_world(world), lmap)
        if self.land:
            reference = with_landing(reference, lmap)
        shift = np.asarray(lmap.origin_shift_m, np.float64)
        spots = [reference.p_world[0, :2] + shift[:2], reference.p_world[-1, :2] + shift[:2]]
        effects = WorldEffects(
            walkers=nave_walkers(self.people, self.seed, spots), dust_probability=self.dust
        )
        wind = None
        if self.gust_mps > 0:
            wind = WindField.church_stack_effect(gust_sigma_mps=self.gust_mps, seed=self.seed)
        return reference, effects, wind


@dataclass
class Flown:
    """A flown spec: its result, the reference and the wall-clock time."""

    spec: FlightSpec
    reference: FlightTrajectory
    result: ClosedLoopResult
    seconds: float

    def summary(self) -> dict[str, Any]:
        return {
            **self.result.summary(),
            "realtime_factor": self.reference.duration_s / self.seconds,
            "flight_s": float(self.result.t_s[-1] - self.result.t_s[0])
            if len(self.result)
            else 0.0,
        }


def fly(world: World, lmap: LocalizationMap, spec: FlightSpec, **loop_options: Any) -> Flown:
    """Fly `spec` in `world` with the localization on `lmap` in the loop (a reference the map
    refuses raises ValueError before anything flies)."""
    reference, effects, wind = spec.inputs(world, lmap)
    loop = ClosedLoop(
        world, lmap, reference, effects=effects, wind=wind, seed=spec.seed, **loop_options
    )
    t0 = time.perf_counter()
    result = loop.run()
    return Flown(spec, reference, result, time.perf_counter() - t0)


def write_flight(output: Path, flown: Flown, lmap: LocalizationMap) -> dict[str, Any]:
    """DIR/flight.json (the summary), DIR/log.npz (every column, the MPC horizons),
    DIR/records.csv (the main columns) and DIR/flight.png (the report)."""
    import matplotlib.pyplot as plt

    output.mkdir(parents=True, exist_ok=True)
    summary = flown.summary()
    result = flown.result
    (output / "flight.json").write_text(json.dumps(summary, indent=2) + "\n")
    result.save(output / "log.npz")
    write_records_csv(output / "records.csv", result)
    figure = flight_report(lmap, result)
    figure.savefig(output / "flight.png", dpi=90)
    plt.close(figure)
    return summary


def write_records_csv(path: Path, result: ClosedLoopResult) -> None:
    """One row per control period: time, true / estimated / desired / reference positions,
    thrust command, tilt, rotor commands, statuses."""
    rotors = result.rotor_speed_cmd_rad_s.shape[1]
    table = np.column_stack(
        [
            result.t_s,
            result.p_true_map,
            result.p_est_map,
            result.p_des_map,
            result.p_ref_map,
            result.yaw_true_rad,
            result.yaw_des_rad,
            result.thrust_cmd_n,
            np.degrees(result.tilt_true_rad),
            result.rotor_speed_cmd_rad_s,
            result.fused_status,
            result.control_status,
        ]
    )
    xyz = lambda name: [f"{a}_{name}_m" for a in "xyz"]  # noqa: E731
    header = ",".join(
        ["t_s", *xyz("true"), *xyz("est"), *xyz("des"), *xyz("ref")]
        + ["yaw_true_rad", "yaw_des_rad", "thrust_cmd_n", "tilt_true_deg"]
        + [f"rotor{i}_cmd_rad_s" for i in range(rotors)]
        + ["fused_status", "control_status"]
    )
    np.savetxt(path, table, delimiter=",", fmt="%.6f", header=header, comments="")


def flight_report(lmap: LocalizationMap, result: ClosedLoopResult, horizons_every_s: float = 15.0):
    """The flight at a glance: the paths over the map's top view with the MPC's predicted
    horizons every `horizons_every_s`; height over time with the horizons; tracking and
    localization errors; tilt (flown and desired); the rotor commands against their limits."""
    import matplotlib.pyplot as plt

    from dronument.eval.plotting import top_view

    fig = plt.figure(figsize=(13, 13), constrained_layout=True)
    grid = fig.add_gridspec(4, 2, height_ratios=[2.2, 1, 1, 1])
    ax = fig.add_subplot(grid[0, :])
    top_view(ax, lmap.octree, float(np.median(result.p_des_map[:, 2])))
    ax.plot(*result.p_des_map[:, :2].T, c="tab:blue", lw=1.5, label="desired")
    ax.plot(*result.p_true_map[:, :2].T, c="k", lw=1, ls="--", label="true (flown)")
    ax.plot(*result.p_est_map[:, :2].T, c="tab:orange", lw=1, alpha=0.8, label="estimate")
    picks = _horizon_picks(result, horizons_every_s)
    for i, k in enumerate(picks):
        h = result.horizons[k]
        ax.plot(
            h[:, 0],
            h[:, 1],
            c="tab:green",
            lw=1.5,
            ls="--",
            marker=".",
            ms=4,
            label="MPC horizon (8 s ahead)" if i == 0 else None,
        )
    end = result.end.label + ("" if result.collision is None else f" ({result.collision.label})")
    errors = (
        f"tracking RMSE {result.tracking_rmse_m:.3f} m, max {result.tracking_max_m:.3f} m; "
        f"fused RMSE {result.fused_rmse_m:.3f} m"
    )
    ax.set_title(f"Closed-loop flight over the map (top view): {errors}; end: {end}")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))

    ax_z = fig.add_subplot(grid[1, :])
    ax_z.plot(result.t_s, result.p_des_map[:, 2], c="tab:blue", lw=1.5, label="desired")
    ax_z.plot(result.t_s, result.p_true_map[:, 2], c="k", lw=1, ls="--", label="true")
    ax_z.plot(result.t_s, result.p_est_map[:, 2], c="tab:orange", lw=1, alpha=0.8, label="estimate")
    for i, k in enumerate(picks):
        ax_z.plot(
            result.t_s[k] + result.horizon_times_s,
            result.horizons[k][:, 2],
            c="tab:green",
            lw=1.5,
            ls="--",
            marker=".",
            ms=4,
            label="MPC horizon (8 s ahead)" if i == 0 else None,
        )
    if np.isfinite(result.touchdown_t_s):
        ax_z.axvline(result.touchdown_t_s, c="tab:red", ls=":", label="touchdown")
    ax_z.set(ylabel="height z [m]", title="Height (map frame)")
    ax_z.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))

    ax_e = fig.add_subplot(grid[2, 0])
    ax_e.plot(
        result.t_s[result.tracked], result.tracking_error_m, c="tab:purple", label="true - desired"
    )
    ax_e.plot(result.t_s, result.fused_error_m, c="tab:orange", lw=0.8, label="estimate - true")
    ax_e.set(ylabel="position error [m]", title="Tracking and localization errors")
    ax_e.legend()

    ax_t = fig.add_subplot(grid[2, 1])
    ax_t.plot(result.t_s, np.degrees(result.tilt_true_rad), c="k", lw=1, label="flown")
    ax_t.plot(result.t_s, np.degrees(result.tilt_des_rad), c="tab:blue", lw=0.8, label="desired")
    ax_t.set(ylabel="tilt [deg]", title="Tilt")
    ax_t.legend()

    ax_m = fig.add_subplot(grid[3, 0])
    for i in range(result.rotor_speed_cmd_rad_s.shape[1]):
        ax_m.plot(result.t_s, result.rotor_speed_cmd_rad_s[:, i], lw=0.8, label=f"rotor {i}")
    saturated = result.mixer_saturated | result.thrust_limited | result.tilt_limited
    if saturated.any():
        ax_m.plot(
            result.t_s[saturated],
            result.rotor_speed_cmd_rad_s[saturated, 0],
            "rx",
            ms=4,
            label="saturated",
        )
    ax_m.set(xlabel="time [s]", ylabel="rotor command [rad/s]", title="Motor commands")
    ax_m.legend(ncol=2, fontsize="small")

    ax_th = fig.add_subplot(grid[3, 1])
    ax_th.plot(result.t_s, result.thrust_cmd_n, c="tab:brown", lw=1)
    ax_th.axhline(result.weight_n, c="grey", ls=":", label="hover thrust")
    ax_th.set(xlabel="time [s]", ylabel="thrust command [N]", title="Collective thrust")
    ax_th.legend()
    for a in (ax_z, ax_e, ax_t, ax_m, ax_th):
        a.grid(True, alpha=0.3)
    return fig


def _horizon_picks(result: ClosedLoopResult, every_s: float) -> list[int]:
    if result.horizons.shape[1] == 0 or len(result) == 0:
        return []
    marks = np.arange(result.t_s[0] + every_s, result.t_s[-1], every_s)
    return sorted(set(int(k) for k in np.searchsorted(result.t_s, marks)))


@dataclass(frozen=True)
class CampaignSpec:
    """The closed-loop campaign: `flights` seeded flights of the paper's trials (cycled) with
    `people` and `dust`, and `gust_flights` more with stack-effect gusts of `gust_mps`."""

    flights: int = 100
    people: int = 3
    dust: float = 0.01
    gust_flights: int = 30
    gust_mps: float = 2.0
    first_seed: int = 0
    trials: tuple[int, ...] = (1, 2, 3)
    extra: dict[str, Any] = field(default_factory=dict)

    def specs(self) -> list[FlightSpec]:
        n = len(self.trials)
        calm = [
            FlightSpec(
                self.trials[i % n], seed=self.first_seed + i, people=self.people, dust=self.dust
            )
            for i in range(self.flights)
        ]
        gusty = [
            FlightSpec(
                self.trials[i % n],
                seed=self.first_seed + self.flights + i,
                people=self.people,
                dust=self.dust,
                gust_mps=self.gust_mps,
            )
            for i in range(self.gust_flights)
        ]
        return calm + gusty


def run_campaign(
    world: World, lmap: LocalizationMap, spec: CampaignSpec = CampaignSpec(), progress: bool = True
) -> dict[str, Any]:
    """Every flight of `spec`, one after the other: the summary (worst flight for the error
    figures, see `summarize`) with one row per flight under "runs"."""
    from tqdm.auto import tqdm

    rows = []
    for flight in tqdm(spec.specs(), desc="closed-loop flights", disable=not progress):
        flown = fly(world, lmap, flight)
        rows.append(
            {
                "trial": flight.trial,
                "seed": flight.seed,
                "gust_mps": flight.gust_mps,
                **flown.summary(),
            }
        )
    return {**summarize(rows), "runs": rows}


def summarize(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The campaign's figures: the worst calm flight's tracking RMSE, the largest tracking error
    and heading RMSE, the worst gusty flight's tracking RMSE, collisions, touchdowns, the worst
    fused RMSE."""
    calm = [r for r in rows if r["gust_mps"] == 0]
    gusty = [r for r in rows if r["gust_mps"] > 0]

    def worst(group: list[dict[str, Any]], key: str) -> Optional[float]:
        return max((r[key] for r in group), default=None)

    return {
        "flights": len(calm),
        "gust_flights": len(gusty),
        "collisions": sum(r["collisions"] for r in rows),
        "touchdowns": sum(r["end"] == "touchdown" for r in rows),
        "tracking_rmse_m": worst(calm, "tracking_rmse_m"),
        "tracking_rmse_median_m": float(np.median([r["tracking_rmse_m"] for r in calm]))
        if calm
        else None,
        "tracking_max_m": worst(calm, "tracking_max_m"),
        "heading_rmse_deg": worst(calm, "heading_rmse_deg"),
        "fused_rmse_m": worst(rows, "fused_rmse_m"),
        "fused_max_m": worst(rows, "fused_max_m"),
        "fused_airborne_rmse_m": worst(rows, "fused_airborne_rmse_m"),
        "fused_rmse_over_5cm_flights": sum(r["fused_rmse_m"] > 0.05 for r in rows),
        "gust_tracking_rmse_m": worst(gusty, "tracking_rmse_m"),
        "gust_tracking_max_m": worst(gusty, "tracking_max_m"),
        "invalid_estimates": sum(r["invalid_estimates"] for r in rows),
        # The supervisor in the loop: flights with a reaction (hold or more) or a warning.
        "flights_with_reactions": sum(
            any(a not in ("none", "warn") for _, a in r.get("reactions", [])) for r in rows
        ),
        "disarmed_aloft": sum((r.get("disarm_height_m") or 0.0) > 0.1 for r in rows),
        "flights_with_warnings": sum(
            any(a == "warn" for _, a in r.get("reactions", [])) for r in rows
        ),
    }
