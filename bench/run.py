#!/usr/bin/env python3
# SPDX-License-Identifier: BSD-3-Clause
"""Benchmark suite: `make bench` writes bench/results.json.

Each entry holds the median and minimum wall time of `n` repeats ("median_s", "min_s", "n"),
and what was measured. Every fast kernel is timed beside its baseline in the same run on the
same inputs, so ratios are meaningful on a noisy shared machine. Single-threaded throughout.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import dronument
import numpy as np

if TYPE_CHECKING:
    from dronument.control.tracker import AxisQp

BENCHMARKS: dict[str, Callable[[], dict[str, dict]]] = {}


def benchmark(group: str):
    def register(fn: Callable[[], dict[str, dict]]):
        BENCHMARKS[group] = fn
        return fn

    return register


def timed(fn: Callable[[], object], repeats: int, warmup: int = 1) -> dict:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return {"median_s": float(np.median(times)), "min_s": float(np.min(times)), "n": repeats}


def scan_rays(
    world: dronument.World, n_poses: int, n_beams: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Lidar-like rays: `n_poses` scans of `n_beams` from random free poses at 1-4 m, tilted up to 5 deg."""
    rng = np.random.default_rng(seed)
    lo, hi = world.bounds()
    origins, dirs = [], []
    angles = np.linspace(-np.pi, np.pi, n_beams, endpoint=False)
    while len(origins) < n_poses:
        p = np.array([rng.uniform(1.0, 29.0), rng.uniform(-8.5, 8.5), rng.uniform(1.0, 4.0)])
        if world.contains(p[None, :])[0]:
            continue
        yaw, roll, pitch = rng.uniform(-np.pi, np.pi), *np.deg2rad(rng.uniform(-5, 5, 2))
        cy, sy, cr, sr, cp, sp = (
            np.cos(yaw),
            np.sin(yaw),
            np.cos(roll),
            np.sin(roll),
            np.cos(pitch),
            np.sin(pitch),
        )
        R = (
            np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
            @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
            @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
        )
        d_body = np.stack([np.cos(angles), np.sin(angles), np.zeros(n_beams)], axis=1)
        origins.append(np.repeat(p[None, :], n_beams, axis=0))
        dirs.append(d_body @ R.T)
    return np.concatenate(origins), np.concatenate(dirs)


@benchmark("raycast")
def bench_raycast() -> dict[str, dict]:
    world = dronument.church()
    octree = world.voxelize(0.10)
    t0 = time.perf_counter()
    octree.prepare_fast_queries()
    build_s = time.perf_counter() - t0
    origins, dirs = scan_rays(world, n_poses=75, n_beams=800, seed=0)
    n = len(dirs)
    max_range = 25.0
    ref = octree.cast_rays(origins, dirs, max_range, method="octomap")
    fast = octree.cast_rays(origins, dirs, max_range)
    both = ref.hit & fast.hit
    agree = float(
        np.mean(np.linalg.norm(ref.hit_map[both] - fast.hit_map[both], axis=1) <= np.sqrt(3) * 0.10)
    )
    what = f"{n} lidar-like rays (75 scans x 800 beams, max 25 m) in the default church octree at 0.10 m"
    results = {
        "raycast.octomap": {
            **timed(lambda: octree.cast_rays(origins, dirs, max_range, method="octomap"), 5),
            "rays": n,
            "what": what + ", OctoMap castRay per ray",
        },
        "raycast.fast": {
            **timed(lambda: octree.cast_rays(origins, dirs, max_range), 21),
            "rays": n,
            "what": what + ", two-level brick walk with empty-box leaps",
            "build_s": build_s,
            "hits_within_one_voxel_of_castray": agree,
            "hit_or_miss_agreement": float(np.mean(ref.hit == fast.hit)),
        },
        "raycast.world_exact": {
            **timed(lambda: world.cast_rays(origins, dirs, max_range), 5),
            "rays": n,
            "what": "the same rays against the analytic world (uniform grid of primitives)",
        },
    }
    for key in results:
        results[key]["us_per_ray"] = results[key]["median_s"] / n * 1e6
    return results


@benchmark("mcl")
def bench_mcl() -> dict[str, dict]:
    from dronument import _core
    from dronument.core.settings import to_native
    from dronument.eval.experiments import church_survey_map
    from dronument.localization import MclSettings

    world = dronument.church()
    octree = church_survey_map(world).octree
    rng = np.random.default_rng(0)
    # One observation: 60 lidar beams and both rangefinders from a pose in the nave, cast into
    # the world (heading frame = world frame at yaw 0).
    pose = np.array([14.0, 1.0, 2.5])
    angles = np.linspace(-np.pi, np.pi, 60, endpoint=False)
    dirs = np.vstack(
        [
            np.stack([np.cos(angles), np.sin(angles), np.zeros(60)], axis=1),
            [[0, 0, 1.0], [0, 0, -1.0]],
        ]
    )
    ranges = world.cast_rays(pose, dirs, 25.0).range_m
    offsets = np.zeros((62, 3))
    weights = np.r_[np.ones(60), 3.0, 3.0]

    def particles(n: int) -> np.ndarray:
        rows = np.zeros((n, 5))
        rows[:, :3] = pose + rng.normal(size=(n, 3)) * [0.3, 0.3, 0.1]
        rows[:, 3] = rng.normal(size=n) * 0.1
        rows[:, 4] = 1.0 / n
        return rows

    results = {}
    for n, model, key in (
        (1000, "likelihood_field", "mcl.update_1000x60.field"),
        (1000, "beam_octomap", "mcl.update_1000x60.raycast"),
        (1000, "beam", "mcl.update_1000x60.beam_fast"),
        (20000, "likelihood_field", "mcl.update_20000x60.field"),
    ):
        settings = MclSettings(
            model=model, min_particles=n, max_particles=n, search_min_particles=0
        )
        mcl = _core.MonteCarloLocalizer(octree._map, to_native(settings, _core.MclParams()), 0)
        start = particles(n)

        def update() -> None:
            mcl.set_particles(start)
            mcl.update(offsets, dirs, ranges, weights, float("nan"))

        repeats = 3 if model == "beam_octomap" else 21
        results[key] = {
            **timed(update, repeats),
            "particles": n,
            "beams": 62,
            "what": f"one MCL measurement update (weigh, KLD resampling, estimate) of {n} particles "
            f"with 60 lidar beams + 2 rangefinders, {model} model, church map from a survey",
        }
    field_s = results["mcl.update_1000x60.field"]["median_s"]
    results["mcl.update_1000x60.field"]["speedup_vs_raycast"] = (
        results["mcl.update_1000x60.raycast"]["median_s"] / field_s
    )
    results["mcl.update_20000x60.field"]["rate_hz"] = (
        1.0 / results["mcl.update_20000x60.field"]["median_s"]
    )
    return results


@benchmark("occlusion")
def bench_occlusion() -> dict[str, dict]:
    from dronument import _core
    from dronument.localization import TargetSettings
    from dronument.map import PrepareParams, prepare_map
    from dronument.sim import TlsScanner, church_stations, simulate_survey

    world = dronument.church()
    survey = simulate_survey(
        world,
        church_stations(count=4, loft=True),
        TlsScanner(azimuth_step_deg=0.2, elevation_step_deg=0.2),
        seed=1,
        progress=False,
    )
    lmap = prepare_map([survey], PrepareParams(granularity_m=0.04), progress=False)
    settings = TargetSettings(d_pla_m=0.5, point_radius_m=0.06).native()
    origin, normal = np.array([14.0, 1.0, 2.5]), np.array([0.0, 0.0, 1.0])
    q_pla = lmap.points_m[np.asarray(_core.slab_points(lmap.points_m, origin, normal, settings))]
    fast = np.asarray(_core.visible_mask(q_pla, origin, normal, settings))
    ref = np.asarray(_core.visible_mask_octomap(lmap.octree._map, q_pla, origin, settings))
    what = (
        f"visibility of the {len(q_pla)} map points within +-0.5 m of the scan plane (Q_pla) from a sensor in "
        f"the nave, church map at 0.04 m from a survey"
    )
    results = {
        "occlusion.target.octomap": {
            **timed(
                lambda: _core.visible_mask_octomap(lmap.octree._map, q_pla, origin, settings), 3
            ),
            "points": len(q_pla),
            "what": what + ", one OctoMap castRay per point",
        },
        "occlusion.target.fast": {
            **timed(lambda: _core.visible_mask(q_pla, origin, normal, settings), 21),
            "points": len(q_pla),
            "what": what + ", range-image z-buffer of the slab's points",
            "agreement_with_octomap": float(np.mean(fast == ref)),
            "visible_fast": int(fast.sum()),
            "visible_octomap": int(ref.sum()),
        },
    }
    results["occlusion.target.fast"]["speedup_vs_octomap"] = (
        results["occlusion.target.octomap"]["median_s"]
        / results["occlusion.target.fast"]["median_s"]
    )
    return results


@benchmark("sim")
def bench_sensors() -> dict[str, dict]:
    from dronument.sim import FlightTrajectory, paper_trial, simulate_flight

    world = dronument.church()
    trial = paper_trial(2, world)
    keep = trial.t_s <= 60.0
    flight_60s = FlightTrajectory(
        *(getattr(trial, k)[keep] for k in ("t_s", "p_world", "v_world", "a_world", "yaw_rad"))
    )
    timing = timed(lambda: simulate_flight(world, flight_60s, seed=0), 5)
    flight = simulate_flight(world, flight_60s, seed=0)
    rays = flight.scan_range_m.size + 2 * len(flight.range_down_m) + flight.depth_m.size
    return {
        "sim.sensors_realtime_factor": {
            **timing,
            "realtime_factor": flight_60s.duration_s / timing["median_s"],
            "flight_s": flight_60s.duration_s,
            "rays": int(rays),
            "what": "all sensor streams of the first 60 s of trial 2 in the default church: 2-D lidar 20 Hz x 800 "
            "beams (each beam at its own pose), up/down rangefinders 100 Hz, 3 IMUs 100 Hz, depth camera "
            "64 x 48 at 3 Hz, ground truth 100 Hz; exact ray casts into the analytic world",
        }
    }


@benchmark("dynamics")
def bench_dynamics() -> dict[str, dict]:
    from dronument.sim import Multirotor

    dt_s, flight_s = 0.002, 2.0
    steps = int(round(flight_s / dt_s))
    vehicle = Multirotor()
    # Hover with a small differential wobble so every term of the model is exercised.
    t = np.arange(steps) * dt_s
    wobble = 20.0 * np.sin(2.0 * np.pi * t)[:, None] * np.array([1.0, -1.0, 1.0, -1.0])
    commands = vehicle.hover_command()[None, :] + wobble

    def fly_ours() -> None:
        vehicle.set_state(p_world=(0.0, 0.0, 5.0))
        vehicle.run(commands, dt_s, wind_world_mps=(0.5, 0.2, 0.0), floor_height_m=0.0)

    ours = timed(fly_ours, 21)
    cpu = []
    for _ in range(21):
        c0 = time.process_time()
        fly_ours()
        cpu.append(time.process_time() - c0)
    entry = {
        # median_s and min_s are per vehicle step; the flight's own times are kept beside them.
        "median_s": ours["median_s"] / steps,
        "min_s": ours["min_s"] / steps,
        "n": ours["n"],
        "flight_median_s": ours["median_s"],
        "steps": steps,
        "us_per_step": ours["median_s"] / steps * 1e6,
        # Wall time on a shared machine includes waiting for a core; CPU time does not.
        "cpu_us_per_step": float(np.median(cpu)) / steps * 1e6,
        "what": f"one vehicle, {flight_s:g} s of flight at {1 / dt_s:g} Hz: RK4 per step, 4 rotors "
        "with motor lag, rotor and body drag, ground effect, floor contact, wind "
        "(Multirotor.run, one call for all steps)",
    }
    results = {"sim.dynamics_step": entry}
    try:
        from rotorpy.vehicles.hummingbird_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor as RotorPyMultirotor
    except ImportError:
        entry["baseline"] = "skipped: rotorpy is not installed (pip install rotorpy)"
        return results
    hover = float(np.sqrt(quad_params["mass"] * 9.81 / (4 * quad_params["k_eta"])))
    initial = {
        "x": np.array([0.0, 0.0, 5.0]),
        "v": np.zeros(3),
        "q": np.array([0.0, 0.0, 0.0, 1.0]),
        "w": np.zeros(3),
        "wind": np.array([0.5, 0.2, 0.0]),
        "rotor_speeds": np.full(4, hover),
    }
    baseline = RotorPyMultirotor(quad_params, initial_state=initial, aero=True)
    rotorpy_commands = hover + wobble

    def fly_rotorpy() -> None:
        state = {k: np.array(v, dtype=float) for k, v in initial.items()}
        for k in range(steps):
            state = baseline.step(state, {"cmd_motor_speeds": rotorpy_commands[k]}, dt_s)

    theirs = timed(fly_rotorpy, 3)
    results["sim.dynamics_step.rotorpy"] = {
        **theirs,
        "steps": steps,
        "us_per_step": theirs["median_s"] / steps * 1e6,
        "what": "the same flight in RotorPy's Multirotor.step (hummingbird parameters, aero on, "
        "SciPy solve_ivp RK45 per step), one Python call per step",
    }
    entry["rotorpy_over_ours"] = theirs["median_s"] / ours["median_s"]
    return results


def _circle(
    t_s: float,
    radius_m: float = 2.0,
    speed_mps: float = 2.5,
    height_m: float = 2.0,
    ramp_s: float = 2.0,
):
    """Position, velocity, acceleration and jerk on a circle flown counter-clockwise from rest
    at (radius, 0): the speed ramps up to `speed_mps` over `ramp_s` (minimum jerk), then holds."""
    tau = min(max(t_s / ramp_s, 0.0), 1.0)
    if t_s < ramp_s:
        s = speed_mps * ramp_s * (2.5 * tau**4 - 3.0 * tau**5 + tau**6)  # arc length
        ds = speed_mps * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
        dds = speed_mps * (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / ramp_s
        ddds = speed_mps * (60 * tau - 180 * tau**2 + 120 * tau**3) / ramp_s**2
    else:
        s, ds, dds, ddds = speed_mps * (0.5 * ramp_s + t_s - ramp_s), speed_mps, 0.0, 0.0
    phi, r = s / radius_m, radius_m
    radial = np.array([np.cos(phi), np.sin(phi), 0.0])
    along = np.array([-np.sin(phi), np.cos(phi), 0.0])
    p = r * radial + np.array([0.0, 0.0, height_m])
    v = ds * along
    a = dds * along - ds * ds / r * radial
    j = (ddds - ds**3 / r**2) * along - 3.0 * ds * dds / r * radial
    return p, v, a, j


@benchmark("loop")
def bench_loop() -> dict[str, dict]:
    from dronument import _core

    flight_s, settle_s = 20.0, 5.0
    dt_s, every = 0.002, 5  # dynamics, rate loop and mixer at 500 Hz; SO(3) controller at 100 Hz
    steps = int(round(flight_s / dt_s))
    references = [_circle(k * dt_s) for k in range(steps + 1)]
    rmse: dict[str, float] = {}

    vehicle = _core.MultirotorParams()
    start = _core.MultirotorState()
    start.p_world, start.v_world = references[0][0], references[0][1]
    start.rotor_speed_rad_s = _core.Multirotor(vehicle).hover_command()
    targets = np.array([references[k + 1][0] for k in range(steps)])
    settled = (np.arange(steps) + 1) * dt_s >= settle_s

    # The MPC tracker's horizontal limits raised for the circle (2.5 m/s, 3.1 m/s^2 centripetal).
    from dataclasses import replace

    from dronument.control import AxisLimits, TrackerSettings

    tracker = replace(TrackerSettings(), horizontal=AxisLimits(3.0, 4.0)).native()
    # The circle goes on past the flight's end by more than the MPC's horizon (7.8 s): the MPC
    # sees a circle, not a trajectory that stops.
    t = np.arange(0.0, flight_s + 10.0, 0.01)
    sampled = [_circle(s) for s in t]
    desired = _core.Trajectory(
        t,
        np.stack([r[0] for r in sampled]),
        np.stack([r[1] for r in sampled]),
        np.stack([r[2] for r in sampled]),
        np.zeros(len(t)),
        False,
    )

    def fly_ours(stage: "_core.ReferenceStage", key: str) -> None:
        control = _core.FlightControl(vehicle=vehicle, control_every=every)
        p, _ = _core.fly_tracked_with_perfect_state(
            vehicle, control, desired, stage, tracker, start, steps, dt_s, every
        )
        errors = (np.asarray(p) - targets)[settled]
        rmse[key] = float(np.sqrt(np.mean(np.sum(np.square(errors), axis=1))))

    ours = timed(lambda: fly_ours(_core.ReferenceStage.direct, "ours"), 5)
    with_mpc = timed(lambda: fly_ours(_core.ReferenceStage.mpc, "mpc"), 5)
    entry = {
        **ours,
        "steps": steps,
        "us_per_step": ours["median_s"] / steps * 1e6,
        "realtime_factor": flight_s / ours["median_s"],
        "tracking_rmse_m": rmse["ours"],
        "what": f"circle of 2 m radius at 2.5 m/s for {flight_s:g} s with perfect state: dynamics, "
        "rate loop and mixer at 500 Hz, the SO(3) controller at 100 Hz on the circle itself (from "
        "rest, the speed ramped up over 2 s), one "
        f"call into C++ for the whole flight; RMSE of the true position after {settle_s:g} s",
    }
    mpc_entry = {
        **with_mpc,
        "steps": steps,
        "us_per_step": with_mpc["median_s"] / steps * 1e6,
        "realtime_factor": flight_s / with_mpc["median_s"],
        "tracking_rmse_m": rmse["mpc"],
        "what": "the same circle through the MPC tracker (horizontal limits 3 m/s, 4 m/s^2; its "
        "virtual vehicle starts at the vehicle's state, without the circle's acceleration) into "
        "the SO(3) controller, both at 100 Hz; RMSE of the true position against the circle "
        f"after {settle_s:g} s",
    }
    results = {"loop.ours": entry, "loop.ours.mpc": mpc_entry}
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.vehicles.crazyflie_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor as RotorPyMultirotor
    except ImportError:
        entry["baseline"] = "skipped: rotorpy is not installed (pip install rotorpy)"
        return results
    rp_dt_s = 0.01
    rp_steps = int(round(flight_s / rp_dt_s))

    def flat(t_s: float) -> dict:
        p, v, a, j = _circle(t_s, height_m=0.0)
        zero = np.zeros(3)
        return {
            "x": p,
            "x_dot": v,
            "x_ddot": a,
            "x_dddot": j,
            "x_ddddot": zero,
            "yaw": 0.0,
            "yaw_dot": 0.0,
            "yaw_ddot": 0.0,
        }

    aero = True  # its rotor drag and body drag on, as ours are

    def fly_rotorpy() -> None:
        hover = float(np.sqrt(quad_params["mass"] * 9.81 / (4 * quad_params["k_eta"])))
        first = flat(0.0)
        state = {
            "x": first["x"],
            "v": first["x_dot"],
            "q": np.array([0.0, 0.0, 0.0, 1.0]),
            "w": np.zeros(3),
            "wind": np.zeros(3),
            "rotor_speeds": np.full(4, hover),
        }
        vehicle = RotorPyMultirotor(quad_params, initial_state=state, aero=aero)
        controller = SE3Control(quad_params)
        errors = []
        for k in range(rp_steps):
            control = controller.update(k * rp_dt_s, state, flat(k * rp_dt_s))
            state = vehicle.step(state, control, rp_dt_s)
            if (k + 1) * rp_dt_s >= settle_s:
                errors.append(state["x"] - flat((k + 1) * rp_dt_s)["x"])
        rmse["rotorpy" if aero else "rotorpy_no_aero"] = float(
            np.sqrt(np.mean(np.sum(np.square(errors), axis=1)))
        )

    theirs = timed(fly_rotorpy, 3)
    aero = False
    fly_rotorpy()
    results["loop.rotorpy"] = {
        **theirs,
        "steps": rp_steps,
        "us_per_step": theirs["median_s"] / rp_steps * 1e6,
        "realtime_factor": flight_s / theirs["median_s"],
        "tracking_rmse_m": rmse["rotorpy"],
        "tracking_rmse_m_no_aero": rmse["rotorpy_no_aero"],
        "what": "the same circle in RotorPy: SE3Control in its own Multirotor (Crazyflie "
        "parameters, its rotor and body drag on as ours are; tracking_rmse_m_no_aero with them "
        "off; SciPy RK45 per step) at 100 Hz; RMSE after 5 s",
    }
    # Per simulated second: ours steps five times as often.
    entry["rotorpy_over_ours"] = theirs["median_s"] / ours["median_s"]
    mpc_entry["rotorpy_over_ours"] = theirs["median_s"] / with_mpc["median_s"]
    mpc_entry["rotorpy_tracking_rmse_m"] = rmse["rotorpy"]
    return results


# OSQP solves every 20th update's QPs (1,200 of 24,000) rather than all: at the tolerances below
# a QP it does not solve runs to max_iter, about a second.
OSQP_STRIDE = 20

# OSQP's settings of the timed baseline: eps_abs and eps_rel at 1e-10 with polishing. OSQP's dual
# residual test is relative to |f| (up to 3e8 here), and the Hessian's flattest direction
# (eigenvalue 0.15, condition 5.7e8) is the first step's snap u_0, so what the test lets through
# moves u_0 by up to 0.2 m/s^4: a relative 2-norm error of ~1e-2 at an objective error of ~1e-10.
# Polishing cannot help where no row is active (most of these QPs). eps_rel 1e-13 and 1e-14 cut
# that error to 1.2e-5 and 1.2e-6 but leave about a fifth of the QPs at max_iter. eps_prim_inf and
# eps_dual_inf at 1e-15: the first step is one control period (10 ms), so its velocity and
# acceleration rows have norms 1.7e-7 and 5e-5, below OSQP's default 1e-4 certificate tolerance,
# and the default reports feasible QPs (their exact optimum is certified) primal infeasible.
OSQP_SETTINGS: dict[str, object] = {
    "verbose": False,
    "eps_abs": 1e-10,
    "eps_rel": 1e-10,
    "eps_prim_inf": 1e-15,
    "eps_dual_inf": 1e-15,
    "max_iter": 200000,
    "polishing": True,
    "polish_refine_iter": 10,
    "warm_starting": True,
}


@contextlib.contextmanager
def c_stdout_silenced():
    """Sends file descriptor 1 (C printf) to /dev/null for the block."""
    sys.stdout.flush()
    saved, null = os.dup(1), os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(null)
        os.close(saved)


def waypoint_flight(flight_s: float, period_s: float) -> list[np.ndarray]:
    """A waypoint per 6 s inside a 6 x 4 x 3 m box, heading turning up to 1.5 rad; seeded."""
    rng = np.random.default_rng(16)
    goals = [
        np.array(
            [rng.uniform(-3, 3), rng.uniform(-2, 2), rng.uniform(1, 4), rng.uniform(-1.5, 1.5)]
        )
        for _ in range(int(np.ceil(flight_s / 6.0)))
    ]
    return [goals[int(i * period_s // 6.0)] for i in range(int(round(flight_s / period_s)))]


# Tolerances of the verification against the exact optimum (not part of any timed path).
# A row of our solution counts as active within ACTIVE_TOLERANCE (1 + |bound|): the solver tracks
# the row values C U + d itself, and A U evaluated from the exported U reproduces them to ~3e-9
# of (1 + |bound|) on this flight, looser than the solver's own 1e-10 feasibility test.
ACTIVE_TOLERANCE = 1e-7
# The equality-constrained optimum on an active set is the QP's optimum when every row holds
# within CERTIFY_TOLERANCE (1 + |bound|) and no multiplier has the wrong sign beyond
# CERTIFY_TOLERANCE times the largest (KKT conditions of a convex QP).
CERTIFY_TOLERANCE = 1e-9


def _bound_scale(bound: np.ndarray) -> np.ndarray:
    return 1.0 + np.abs(np.where(np.isfinite(bound), bound, 0.0))


def active_sides(qp: AxisQp, x: np.ndarray, tolerance: float) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the rows of A x at their upper and at their lower bound within `tolerance`."""
    r = qp.A @ x
    upper = np.isfinite(qp.upper) & (np.abs(r - qp.upper) <= tolerance * _bound_scale(qp.upper))
    lower = np.isfinite(qp.lower) & (np.abs(r - qp.lower) <= tolerance * _bound_scale(qp.lower))
    return upper, lower & ~upper


def equality_optimum(
    qp: AxisQp, upper: np.ndarray, lower: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """min 1/2 x' H x + f' x with the masked rows held at their bounds, and the multipliers y of
    every row in OSQP's sign (H x + f + A' y = 0, y > 0 at an upper bound). The KKT matrix
    [H A_a'; A_a 0] has unit-norm constraint rows (the rows' norms span eight decades here); LU in
    double precision, then iterative refinement with residuals in long double, so the result is
    exact to about cond * 1e-19 rather than cond * 1e-16."""
    import scipy.linalg

    active = np.flatnonzero(upper | lower)
    n, k = len(qp.f), len(active)
    scale = 1.0 / np.linalg.norm(qp.A[active], axis=1)
    A_a = qp.A[active] * scale[:, None]
    kkt = np.zeros((n + k, n + k))
    kkt[:n, :n], kkt[:n, n:], kkt[n:, :n] = qp.H, A_a.T, A_a
    rhs = np.concatenate(
        [-qp.f, np.where(upper[active], qp.upper[active], qp.lower[active]) * scale]
    )
    lu = scipy.linalg.lu_factor(kkt)
    z = scipy.linalg.lu_solve(lu, rhs).astype(np.longdouble)
    kkt_long, rhs_long = kkt.astype(np.longdouble), rhs.astype(np.longdouble)
    for _ in range(4):
        residual = (rhs_long - kkt_long @ z).astype(float)
        z += scipy.linalg.lu_solve(lu, residual).astype(np.longdouble)
    y = np.zeros(len(qp.lower))
    y[active] = z[n:].astype(float) * scale
    return z[:n].astype(float), y


def exact_optimum(qp: AxisQp, x_guess: np.ndarray, max_changes: int = 50):
    """The QP's optimum from the active set of `x_guess`, certified by the KKT conditions; a row
    violated is added, a multiplier of the wrong sign dropped, one at a time. Returns x, y and the
    number of such changes, or None when no certified set is found within `max_changes`."""
    upper, lower = active_sides(qp, x_guess, ACTIVE_TOLERANCE)
    for changes in range(max_changes + 1):
        x, y = equality_optimum(qp, upper, lower)
        r = qp.A @ x
        above = np.where(upper, -np.inf, (r - qp.upper) / _bound_scale(qp.upper))
        below = np.where(lower, -np.inf, (qp.lower - r) / _bound_scale(qp.lower))
        largest = max(float(np.abs(y).max()), 1.0)
        wrong = np.where(upper, -y, np.where(lower, y, -np.inf)) / largest
        violation, sign = max(above.max(), below.max()), wrong.max()
        if violation <= CERTIFY_TOLERANCE and sign <= CERTIFY_TOLERANCE:
            return x, y, changes
        if violation >= sign:
            i = int(np.argmax(np.maximum(above, below)))
            upper[i], lower[i] = above[i] >= below[i], below[i] > above[i]
        else:
            i = int(np.argmax(wrong))
            upper[i] = lower[i] = False
    return None


def multipliers_on_active_set(qp: AxisQp, x: np.ndarray) -> np.ndarray:
    """Least-squares multipliers of a solution on its own active rows: A_a' y_a = -(H x + f)."""
    upper, lower = active_sides(qp, x, ACTIVE_TOLERANCE)
    active = np.flatnonzero(upper | lower)
    y = np.zeros(len(qp.lower))
    if len(active):
        scale = 1.0 / np.linalg.norm(qp.A[active], axis=1)
        y_scaled = np.linalg.lstsq((qp.A[active] * scale[:, None]).T, -(qp.H @ x + qp.f))[0]
        y[active] = y_scaled * scale
    return y


def kkt_residuals(qp: AxisQp, x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """KKT residuals of (x, y): stationarity |H x + f + A' y| relative to the largest of |H x|,
    |f|, |A' y| (OSQP's normalization), primal violation relative to 1 + |bound|, complementarity
    |y_i| times the distance to the bound on y_i's side relative to 1 + |objective|, and wrong-sign
    multipliers (y_i > 0 where the row has no upper bound, y_i < 0 without a lower one) relative to
    the largest |y_i|; all infinity norms."""
    r, gradient = qp.A @ x, qp.H @ x + qp.f
    stationarity = np.abs(gradient + qp.A.T @ y).max() / max(
        np.abs(qp.H @ x).max(), np.abs(qp.f).max(), np.abs(qp.A.T @ y).max(), 1e-300
    )
    primal = np.maximum(
        (r - qp.upper) / _bound_scale(qp.upper), (qp.lower - r) / _bound_scale(qp.lower)
    )
    distance = np.where(y > 0, np.abs(qp.upper - r), np.where(y < 0, np.abs(r - qp.lower), 0.0))
    objective = 0.5 * x @ qp.H @ x + qp.f @ x
    complementarity = np.abs(y) * np.where(np.isfinite(distance), distance, 0.0)
    wrong = np.where(np.isfinite(qp.upper), 0.0, np.maximum(y, 0.0)) + np.where(
        np.isfinite(qp.lower), 0.0, np.maximum(-y, 0.0)
    )
    return {
        "stationarity": float(stationarity),
        "primal": float(max(primal.max(), 0.0)),
        "complementarity": float(complementarity.max() / (1.0 + abs(objective))),
        "dual_sign": float(wrong.max() / max(np.abs(y).max(), 1e-300)),
    }


def horizon_response(C: np.ndarray, step_s: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Position, velocity, acceleration and jerk of x_1..x_N (N x 4) driven by snap U from a zero
    state: velocity to jerk are the state rows of the hard QP's A, the position integrates them
    (the chain's exact discretization, snap held over each step)."""
    n = len(step_s)
    states = np.zeros((n + 1, 4))
    states[1:, 1:] = (C[: 3 * n] @ U).reshape(n, 3)
    for k, dt in enumerate(step_s):
        v, a, j = states[k, 1:]
        states[k + 1, 0] = states[k, 0] + dt * v + dt**2 / 2 * a + dt**3 / 6 * j + dt**4 / 24 * U[k]
    return states[1:]


@benchmark("control")
def bench_control() -> dict[str, dict]:
    from dronument.control import MpcTracker, QpStatus

    tracker = MpcTracker()
    period_s, flight_s = tracker.settings.control_period_s, 60.0
    goals = waypoint_flight(flight_s, period_s)
    per_update, qps, softened, iterations = [], [], 0, []
    for i, goal in enumerate(goals):
        out = tracker.update(i * period_s, goal)
        per_update.append(sum(out.solve_time_s))
        softened += sum(s == QpStatus.SOFTENED for s in out.status)
        iterations.append(sum(out.iterations))
        assert all(s in (QpStatus.SOLVED, QpStatus.SOFTENED) for s in out.status), out.status
        qps.append([(tracker.axis_qp(a), out.braking[a]) for a in range(4)])
    ours = np.asarray(per_update)
    entry = {
        "median_s": float(np.median(ours)),
        "min_s": float(np.min(ours)),
        "p99_s": float(np.percentile(ours, 99)),
        "n": len(ours),
        "softened_qps": int(softened),
        "median_iterations_per_update": float(np.median(iterations)),
        "what": f"one MpcTracker update's four warm-started QP solves (x, y, z, heading; 40 "
        f"steps, dual active set), timed in C++; median and p99 over a {flight_s:g} s waypoint "
        f"flight at {1 / period_s:g} Hz (a new waypoint every 6 s)",
    }
    results = {"control.mpc_solve": entry}
    try:
        import osqp
        import scipy  # noqa: F401  (the exact optimum's LU)
    except ImportError:
        entry["baseline"] = "skipped: osqp or scipy is not installed (pip install osqp scipy)"
        return results
    sampled = qps[::OSQP_STRIDE]
    theirs, solutions = solve_with_osqp(sampled)
    baseline = np.asarray(theirs)
    ours_sampled = ours[::OSQP_STRIDE]
    statuses = Counter(status for status, _, _ in solutions)
    step_s = np.diff(tracker.horizon_times_s, prepend=0.0)
    results["control.mpc_solve.osqp"] = {
        "median_s": float(np.median(baseline)),
        "min_s": float(np.min(baseline)),
        "p99_s": float(np.percentile(baseline, 99)),
        "n": len(baseline),
        "osqp_version": osqp.__version__,
        "settings": {k: v for k, v in OSQP_SETTINGS.items() if k != "verbose"},
        "qps": len(solutions),
        "statuses": dict(statuses),
        "not_solved": len(solutions) - statuses["solved"],
        **agreement([qp for update in sampled for qp, _ in update], solutions, step_s),
        "ours_median_s_same_updates": float(np.median(ours_sampled)),
        "what": f"OSQP on the same exported QPs (H, f, A, bounds of each axis) of every "
        f"{OSQP_STRIDE}th update of the flight, one solver per axis and Hessian, warm-started "
        "from the previous sampled update; per update the sum of OSQP's own update, solve and "
        "polish times over the four axes, QPs it did not solve included. Agreement: ours and "
        "OSQP's solutions against each QP's exact optimum (exact_optimum), relative to "
        "max(1, |optimum|) in the 2-norm, in the H norm sqrt(e' H e) and in the objective; "
        "the predicted horizon's position and velocity differences; KKT residuals (kkt_residuals) "
        "of ours with multipliers fitted on its active rows and of OSQP's (x, y)",
    }
    entry["osqp_over_ours"] = float(np.median(baseline) / np.median(ours_sampled))
    return results


def solve_with_osqp(sampled: list[list[tuple[AxisQp, bool]]]) -> tuple[list[float], list[tuple]]:
    """OSQP on the sampled updates' QPs: per update the seconds OSQP reports, per QP its status,
    x and y."""
    import osqp
    import scipy.sparse as sparse

    solvers: dict[tuple, osqp.OSQP] = {}
    seconds_per_update, solutions = [], []
    for update in sampled:
        seconds = 0.0
        for axis, (qp, braking) in enumerate(update):
            key = (axis, qp.softened, braking)  # one solver per Hessian, warm along the flight
            if key not in solvers:
                solver = osqp.OSQP()
                H, A = sparse.triu(qp.H, format="csc"), sparse.csc_matrix(qp.A)
                solver.setup(H, qp.f, A, qp.lower, qp.upper, **OSQP_SETTINGS)
                solvers[key] = solver
            else:
                solvers[key].update(q=qp.f, l=qp.lower, u=qp.upper)
            with c_stdout_silenced():  # OSQP's C code prints polishing notes even when quiet
                result = solvers[key].solve()
            seconds += result.info.update_time + result.info.solve_time + result.info.polish_time
            solutions.append((result.info.status, result.x.copy(), result.y.copy()))
        seconds_per_update.append(seconds)
    return seconds_per_update, solutions


def agreement(qps: list[AxisQp], osqp_solutions: list[tuple], step_s: np.ndarray) -> dict:
    """Ours and OSQP's solutions against each QP's certified exact optimum (not timed)."""
    n = len(step_s)
    C = next(qp.A for qp in qps if not qp.softened)
    rows: dict[str, list[dict]] = {"ours": [], "osqp": [], "osqp_not_solved": []}
    kkt: dict[str, list[dict]] = {"ours": [], "osqp": []}
    changes, uncertified = [], 0
    for qp, (status, x_osqp, y_osqp) in zip(qps, osqp_solutions):
        kkt["ours"].append(
            kkt_residuals(qp, qp.solution, multipliers_on_active_set(qp, qp.solution))
        )
        if status == "solved":
            kkt["osqp"].append(kkt_residuals(qp, x_osqp, y_osqp))
        exact = exact_optimum(qp, qp.solution)
        if exact is None:
            uncertified += 1
            continue
        x_exact, _, changed = exact
        changes.append(changed)
        rows["ours"].append(difference(qp, qp.solution, x_exact, C, step_s))
        key = "osqp" if status == "solved" else "osqp_not_solved"
        rows[key].append(difference(qp, x_osqp, x_exact, C, step_s))
    hessians = {"hard": next(qp.H for qp in qps if not qp.softened)}
    hessians.update({"soft": qp.H for qp in qps if qp.softened})
    out: dict[str, object] = {
        "certified_qps": len(changes),
        "uncertified_qps": uncertified,
        "max_active_set_changes": int(max(changes, default=0)),
        "hessian_condition": {k: float(np.linalg.cond(H)) for k, H in hessians.items()},
        "horizon_steps": n,
    }
    for name, values in rows.items():
        if values:
            out[f"{name}_vs_exact"] = summarize(values)
    if rows["osqp_not_solved"]:  # x of a QP OSQP did not solve: only how far it stopped
        out["osqp_not_solved_vs_exact"] = {
            k: v
            for k, v in out["osqp_not_solved_vs_exact"].items()
            if k.endswith("solution_difference") or k == "qps"
        }
    for name, values in kkt.items():
        out[f"kkt_{name}"] = {k: max(v[k] for v in values) for k in values[0]} if values else {}
    return out


def difference(
    qp: AxisQp, x: np.ndarray, x_exact: np.ndarray, C: np.ndarray, step_s: np.ndarray
) -> dict[str, float]:
    """One solution against the exact optimum: relative 2-norm, H norm and objective, and the
    largest difference of the predicted position (m), velocity (m/s) and first snap input."""
    e, n = x - x_exact, len(step_s)

    def objective(z: np.ndarray) -> float:
        return float(0.5 * z @ qp.H @ z + qp.f @ z)

    optimum = objective(x_exact)
    response = horizon_response(C, step_s, e[:n])
    return {
        "solution": float(np.linalg.norm(e) / max(np.linalg.norm(x_exact), 1.0)),
        "h_norm": float(np.sqrt(max(e @ qp.H @ e, 0.0) / max(x_exact @ qp.H @ x_exact, 1.0))),
        "objective": float(abs(objective(x) - optimum) / max(abs(optimum), 1.0)),
        "position_m": float(np.abs(response[:, 0]).max()),
        "velocity_mps": float(np.abs(response[:, 1]).max()),
        "first_snap": float(abs(e[0])),
    }


def summarize(values: list[dict[str, float]]) -> dict[str, float]:
    solution = np.array([v["solution"] for v in values])
    return {
        "qps": len(values),
        "max_relative_solution_difference": float(solution.max()),
        "median_relative_solution_difference": float(np.median(solution)),
        "solutions_beyond_1e-6": int(np.sum(solution > 1e-6)),
        "max_relative_h_norm_difference": max(v["h_norm"] for v in values),
        "max_relative_objective_difference": max(v["objective"] for v in values),
        "max_position_difference_m": max(v["position_m"] for v in values),
        "max_velocity_difference_mps": max(v["velocity_mps"] for v in values),
        "max_first_snap_difference_mps4": max(v["first_snap"] for v in values),
    }


PREPARE_CHILD = """
import json, resource, sys, time
import numpy as np
from dronument.io import Cloud
from dronument.map import prepare_map
data = np.load(sys.argv[1])
cloud = Cloud(points=data["points"], station=data["station"], station_origins_m=data["origins"])
t0 = time.perf_counter()
prepared = prepare_map([cloud], progress=False)
seconds = time.perf_counter() - t0
print(json.dumps({"seconds": seconds, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "stats": prepared.stats}))
"""


@benchmark("map")
def bench_map_prepare() -> dict[str, dict]:
    import subprocess
    import sys
    import tempfile

    from dronument.sim import TlsScanner, church_stations, simulate_survey

    world = dronument.church()
    scanner = TlsScanner(azimuth_step_deg=0.14, elevation_step_deg=0.14)
    survey = simulate_survey(world, church_stations(count=4), scanner, seed=0, progress=False)
    n = 10_000_000
    keep = (
        np.sort(np.random.default_rng(0).choice(len(survey), n, replace=False))
        if len(survey) > n
        else slice(None)
    )
    runs = []
    with tempfile.TemporaryDirectory() as scratch:
        path = f"{scratch}/survey.npz"
        np.savez(
            path,
            points=survey.points[keep],
            station=survey.station[keep],
            origins=survey.station_origins_m,
        )
        for _ in range(2):  # each run in a fresh process, so its peak memory is its own
            out = subprocess.run(
                [sys.executable, "-c", PREPARE_CHILD, path],
                capture_output=True,
                text=True,
                check=True,
            )
            runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    seconds = [r["seconds"] for r in runs]
    return {
        "map.prepare_10M": {
            "median_s": float(np.median(seconds)),
            "min_s": float(np.min(seconds)),
            "n": len(runs),
            "peak_rss_mb": max(r["peak_rss_mb"] for r in runs),
            "raw_points": runs[0]["stats"]["raw_points"],
            "map_points": runs[0]["stats"]["map_points"],
            "stage_seconds": runs[0]["stats"]["seconds"],
            "what": "simulated 4-station TLS survey of the default church, 10M raw points -> finished 0.10 m map "
            "(voxel average, median, outliers, uniform sampling, ground, carved octree, ray caster); "
            "peak_rss_mb includes loading the survey",
        }
    }


def _church_pipeline_setup():
    from dronument.eval.reference import truth_in_map
    from dronument.map import prepare_map
    from dronument.sim import (
        TlsScanner,
        church_stations,
        paper_trial,
        simulate_flight,
        simulate_survey,
    )

    world = dronument.church()
    survey = simulate_survey(
        world,
        church_stations(count=4, loft=True),
        TlsScanner(azimuth_step_deg=0.4, elevation_step_deg=0.4),
        seed=1,
        progress=False,
    )
    lmap = prepare_map([survey], progress=False)
    flight = simulate_flight(world, paper_trial(1, world), seed=3)
    return world, lmap, flight, truth_in_map(flight, lmap.origin_shift_m)


@benchmark("icp")
def bench_icp() -> dict[str, dict]:
    from dataclasses import replace

    from dronument import _core
    from dronument.localization import BundleSettings, Localizer, PipelineSettings

    _, lmap, flight, (tt, pt, yt) = _church_pipeline_setup()
    # Bundles of 5 raw scans (no voxel sampling: about 4000 points) at five moments of trial 1,
    # each with its visible target, from a guess off as dead reckoning over a few ICP periods
    # would be: 3 cm and 0.5 degrees.
    cases = []
    for cut_s in (12.0, 22.0, 32.0, 42.0, 52.0):
        keep = flight.scan_stamp_s < cut_s
        part = replace(
            flight, scan_stamp_s=flight.scan_stamp_s[keep], scan_range_m=flight.scan_range_m[keep]
        )
        loc = Localizer(lmap, PipelineSettings(bundle=BundleSettings(scans=5, voxel_m=0.0)), seed=0)
        loc.set_initial_pose(pt[0], yt[0], (0.1, 0.1, 0.05, 0.03))
        res = loc.run(part, progress=False)
        ref, w = loc.last_reference()
        target = loc.target_points()
        t_ref = res.local.t_s[-1]
        truth = np.array(
            [
                np.interp(t_ref, tt, pt[:, 0]),
                np.interp(t_ref, tt, pt[:, 1]),
                np.interp(t_ref, tt, np.unwrap(yt)),
            ]
        )
        cases.append((ref, w, target, truth, truth + np.array([0.03, -0.02, np.radians(0.5)])))

    def err(r, truth):
        return float(np.hypot(*(r["pose"][:2] - truth[:2]))), float(
            abs(np.degrees(r["pose"][2] - truth[2]))
        )

    params = _core.IcpParams()  # the defaults, as the empty settings were
    fast_t, pcl_t, build_t, fast_e, pcl_e, fast_it, pcl_it, points = [], [], [], [], [], [], [], []
    for ref, w, target, truth, guess in cases:
        grid = _core.IcpTarget(target, 0.05, 0.15, 0.3)
        fast_t.append(timed(lambda: _core.icp2d(ref, grid, guess, params, w), 21)["median_s"])
        pcl_t.append(timed(lambda: _core.icp2d_pcl(ref, target, guess, params), 5)["median_s"])
        build_t.append(timed(lambda: _core.IcpTarget(target, 0.05, 0.15, 0.3), 11)["median_s"])
        f, p = _core.icp2d(ref, grid, guess, params, w), _core.icp2d_pcl(ref, target, guess, params)
        fast_e.append(err(f, truth))
        pcl_e.append(err(p, truth))
        fast_it.append(int(f["iterations"]))
        pcl_it.append(int(p["iterations"]))
        points.append(len(ref))
    what = (
        f"point-to-point ICP of bundles of 5 lidar scans ({min(points)}-{max(points)} points) against their "
        f"visible targets at 5 moments of trial 1 in the church, guess off by 3.6 cm and 0.5 deg, median, "
        f"one-to-one and RANSAC rejectors, the same stopping rule; per-bundle medians, then the median "
        f"over bundles"
    )
    results = {
        "icp.bundle_4000.pcl": {
            "median_s": float(np.median(pcl_t)),
            "min_s": float(np.min(pcl_t)),
            "n": len(cases),
            "points": int(np.median(points)),
            "what": what + "; PCL IterativeClosestPoint (its k-d tree built per call)",
            "error_m": float(np.median([e[0] for e in pcl_e])),
            "error_yaw_deg": float(np.median([e[1] for e in pcl_e])),
            "iterations": pcl_it,
        },
        "icp.bundle_4000.fast": {
            "median_s": float(np.median(fast_t)),
            "min_s": float(np.min(fast_t)),
            "n": len(cases),
            "points": int(np.median(points)),
            "what": what + "; ours, nearest-point raster built beforehand (once per 0.5 m "
            "of motion in the pipeline)",
            "error_m": float(np.median([e[0] for e in fast_e])),
            "error_yaw_deg": float(np.median([e[1] for e in fast_e])),
            "iterations": fast_it,
            "speedup_per_bundle": [float(p / f) for p, f in zip(pcl_t, fast_t)],
        },
        "icp.target_raster_build": {
            "median_s": float(np.median(build_t)),
            "min_s": float(np.min(build_t)),
            "n": len(cases),
            "what": "building the nearest-point raster and normals of those targets",
        },
    }
    results["icp.bundle_4000.fast"]["speedup_vs_pcl"] = float(
        np.median(results["icp.bundle_4000.fast"]["speedup_per_bundle"])
    )
    results["icp.bundle_4000.fast"]["speedup_vs_pcl_with_build"] = float(
        np.median([p / (f + b) for p, f, b in zip(pcl_t, fast_t, build_t)])
    )
    return results


@benchmark("pipeline")
def bench_pipeline() -> dict[str, dict]:
    from dronument.localization import Localizer

    _, lmap, flight, (tt, pt, yt) = _church_pipeline_setup()
    runs, setups = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        loc = Localizer(
            lmap, seed=0
        )  # per-map set-up: likelihood field, flight space, sorted points
        loc.set_initial_pose(pt[0], yt[0], (0.1, 0.1, 0.05, 0.03))
        t1 = time.perf_counter()
        loc.run(flight, progress=False)
        setups.append(t1 - t0)
        runs.append(time.perf_counter() - t1)
    entry = {
        "median_s": float(np.median(runs)),
        "min_s": float(np.min(runs)),
        "n": len(runs),
        "setup_median_s": float(np.median(setups)),
    }
    entry["realtime_factor"] = flight.duration_s / entry["median_s"]
    entry["flight_s"] = flight.duration_s
    entry["what"] = (
        "paper trial 1 in the church (67 s) through MCL (3 Hz while ICP holds, 10 Hz otherwise), "
        "scan-bundle ICP (10 Hz), vertical estimate (50 Hz) and Kalman filter (100 Hz), one thread, "
        "from the takeoff pose; the per-map set-up of the localizer is timed apart (setup_median_s)"
    )
    return {"pipeline.realtime_factor": entry}


ENDURANCE_CHILD = """
import json, sys
import dronument
from dronument.eval.endurance import endurance_run
from dronument.eval.experiments import church_survey_map
world = dronument.church()
lmap = church_survey_map(world)
run = endurance_run(world, lmap, duration_s=float(sys.argv[1]), drain=sys.argv[2] == "1",
                    progress=False)
print(json.dumps({"summary": run.summary(), "windows": [vars(w) for w in run.windows]}))
"""


@benchmark("endurance")
def bench_endurance() -> dict[str, dict]:
    """One hour of laps localized as it goes, drained after every 10 s piece, against the same
    hour with every estimate kept in the localizer; each in a fresh process."""
    duration_s = 3600.0
    runs = {}
    for drain in (True, False):
        out = subprocess.run(
            [sys.executable, "-c", ENDURANCE_CHILD, str(duration_s), "1" if drain else "0"],
            capture_output=True,
            text=True,
            check=True,
        )
        runs[drain] = json.loads(out.stdout.strip().splitlines()[-1])
    drained, kept = runs[True]["summary"], runs[False]["summary"]
    localize_s = [w["localize_s"] for w in runs[True]["windows"]]
    entry = {
        "median_s": float(np.median(localize_s)),
        "min_s": float(np.min(localize_s)),
        "n": len(localize_s),
        "drained": drained,
        "kept_baseline": kept,
        "windows": runs[True]["windows"],
        "what": "a one-hour flight (takeoff, then laps of a 4 x 1.5 m loop in the nave) with "
        "every sensor polled live every 10 s and each piece localized at once by the full "
        "pipeline from the takeoff pose; median_s/min_s: localization time per 5-min window; "
        "drained: estimates handed over after every piece (Localizer.drain), kept_baseline: the "
        "same hour with every estimate left in the localizer (resident memory of the process "
        "at the end of each window; the first window includes the map and imports)",
    }
    return {"pipeline.one_hour": entry}


def _church_loop_flight(lmap) -> "dronument.sim.trajectory.FlightTrajectory":
    """About 30 s in the church (map frame): takeoff at (8, 0) (world) to 1.5 m, a 4 x 1.5 m loop of
    level legs along and across the nave with stops, landing."""
    from dronument.control.references import concatenate, landing, takeoff
    from dronument.sim.dynamics import MultirotorSettings
    from dronument.sim.trajectory import plan

    shift = np.asarray(lmap.origin_shift_m)
    floor_map = lmap.ground_z(8.0 - shift[0], 0.0 - shift[1])
    start = np.array([8.0, 0.0, 0.0]) - shift
    start[2] = floor_map + MultirotorSettings().rest_height_m
    up = takeoff(start, 1.5, hover_s=1.0)
    top = up.p_world[-1]
    legs = [top, top + [4.0, 0.0, 0.0], top + [4.0, -1.5, 0.0], top + [0.0, -1.5, 0.0], top]
    laps = plan(legs, 1.2, hover_s=[0.0, 0.3, 0.3, 0.3, 0.3])
    return concatenate(up, laps, landing(laps.p_world[-1], floor_map))


@benchmark("closed_loop")
def bench_closed_loop() -> dict[str, dict]:
    from dronument.control.loop import ClosedLoop
    from dronument.eval.experiments import church_survey_map

    world = dronument.church()
    lmap = church_survey_map(world)
    reference = _church_loop_flight(lmap)
    flight_s = 30.0  # of the reference's 38 s: into the landing's descent
    setup, run, results = [], [], []
    for repeat in range(4):  # the first is a warm-up
        t0 = time.perf_counter()
        loop = ClosedLoop(world, lmap, reference, seed=0)
        t1 = time.perf_counter()
        result = loop.run(float(reference.t_s[0]) + flight_s)
        t2 = time.perf_counter()
        if repeat:
            setup.append(t1 - t0)
            run.append(t2 - t1)
            results.append(result)
    entry = {
        "median_s": float(np.median(run)),
        "min_s": float(np.min(run)),
        "n": len(run),
        "setup_median_s": float(np.median(setup)),
        "flight_s": flight_s,
        "realtime_factor": flight_s / float(np.median(run)),
        "tracking_rmse_m": results[0].tracking_rmse_m,
        "tracking_max_m": results[0].tracking_max_m,
        "fused_rmse_m": results[0].fused_rmse_m,
        "collision": results[0].collision is not None,
        "what": f"the first {flight_s:.0f} s of a church flight (takeoff, a loop of level legs, "
        "landing) in "
        "closed loop: dynamics at 500 Hz, every sensor (lidar, both rangefinders, 3 IMUs, depth "
        "camera) generated from the flown states, the full localization, the MPC tracker and the "
        "SO(3) controller at 100 Hz on the estimate; one thread; the loop's set-up (localizer "
        "per-map set-up "
        "included) timed apart (setup_median_s)",
    }
    return {"loop.realtime_factor": entry}


@benchmark("mission")
def bench_mission() -> dict[str, dict]:
    from dronument import _core
    from dronument.map.occupancy import OccupancyMap
    from dronument.mission import default_spec_path, load_spec, mission_from_spec
    from dronument.mission.camera import camera_axes
    from dronument.mission.navigator import MISSION_DEPTH

    mission = mission_from_spec(load_spec(default_spec_path()))
    world = mission.world
    plans = []
    for _ in range(3):
        mission._plan = None
        plans.append(mission.plan().planning_s)
    # Depth frames of the mission's camera (160 x 120, 87 x 58 deg) from poses along the nave.
    cam = MISSION_DEPTH
    u = np.tan(np.linspace(-0.5, 0.5, cam.width) * cam.hfov_rad)
    v = np.tan(np.linspace(-0.5, 0.5, cam.height) * cam.vfov_rad)
    rng = np.random.default_rng(5)
    frames = []
    for k in range(20):
        origin = np.array([rng.uniform(4, 28), rng.uniform(-3, 3), rng.uniform(1.5, 11)])
        f, r, d = camera_axes(rng.uniform(-np.pi, np.pi), rng.uniform(-0.2, 0.2))
        uu, vv = np.meshgrid(u, v)
        dirs = f + uu[..., None] * r + vv[..., None] * d
        dirs = (dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)).reshape(-1, 3)
        ranges = world.cast_rays(origin, dirs, cam.max_range_m).range_m
        ranges = np.where(ranges <= cam.max_range_m, ranges, np.nan)
        frames.append((origin, dirs, ranges))
    lo, hi = world.bounds()
    shape = tuple(int(np.ceil((hi[a] - lo[a]) / 0.2)) for a in range(3))
    ones = np.ones(cam.width * cam.height, np.uint8)
    uu, vv = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
    half = ((uu % 2 == 0) & (vv % 2 == 0)).ravel().astype(np.uint8)

    def ours(frees) -> None:
        seen = _core.SeenSpace(lo, shape, 0.2, free_range_m=5.0, clear_range_m=1.5)
        for k, (o, dirs, ranges) in enumerate(frames):
            seen.integrate(float(k), o, dirs, ranges, ones, frees)

    def octomap() -> None:
        tree = OccupancyMap(0.2)
        for o, dirs, ranges in frames:
            end = o + dirs * np.where(np.isfinite(ranges), np.minimum(ranges, 5.0), 5.0)[:, None]
            tree.insert_scan(o, end, 5.0)

    what = (
        "integrating 20 depth frames of 160 x 120 pixels (87 x 58 deg, returns to 10 m) from "
        "poses in the church's nave into a 0.2 m grid, free space walked to 5 m"
    )
    base = {**timed(octomap, 3), "what": what + ": OctoMap insertPointCloud (discretized)"}
    full = {**timed(lambda: ours(ones), 5), "what": what + ": the seen space, every pixel"}
    coarse = {
        **timed(lambda: ours(half), 5),
        "what": what + ": the seen space as the mission flies it (every pixel's return a hit, "
        "free space walked by every other pixel of every other row)",
    }
    for entry in (full, coarse):
        entry["speedup_vs_octomap"] = base["median_s"] / entry["median_s"]
    plan_entry = {
        "median_s": float(np.median(plans)),
        "min_s": float(np.min(plans)),
        "n": len(plans),
        "objects": len(mission.plan().objects),
        "shots": mission.plan().shot_count,
        "what": "planning the default church mission (objects' viewpoints with occlusion on the "
        "map, the tour, A* ways, the trajectory and its check), one thread",
    }
    return {
        "mission.seen_space.octomap": base,
        "mission.seen_space.every_pixel": full,
        "mission.seen_space.flown": coarse,
        "mission.plan_default": plan_entry,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--output", type=Path, default=Path("bench/results.json"))
    parser.add_argument(
        "--only", nargs="*", default=None, help=f"groups to run: {sorted(BENCHMARKS)}"
    )
    args = parser.parse_args()
    results = json.loads(args.output.read_text()) if args.output.exists() else {}
    for group, fn in BENCHMARKS.items():
        if args.only and group not in args.only:
            continue
        print(f"running {group} ...", flush=True)
        for name, entry in fn().items():
            results[name] = entry
            print(f"  {name:<28} median {entry['median_s'] * 1e3:10.3f} ms  (n={entry['n']})")
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        ).stdout.strip()
    except OSError:
        commit = ""
    results["meta"] = {
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": platform.processor() or platform.machine(),
        "python": platform.python_version(),
        "commit": commit,
        "threads": 1,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
