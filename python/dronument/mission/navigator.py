# SPDX-License-Identifier: BSD-3-Clause
"""Flying a documentation mission in the closed loop, with visibility-constrained navigation.

The front depth camera's frames, placed with the estimate, accumulate into a seen-space grid
(:class:`dronument._core.SeenSpace`): the space its rays crossed is seen free, and returns on
surfaces the map does not have (a 1 cm rope, a person) are obstacles. At 10 Hz the next seconds
of the desired trajectory are checked: the vehicle moves only into space the map knows free
(the plan) and the camera has seen free, and keeps `obstacle_clearance_m` from what the camera
saw. A leg that fails is cut (a smooth stop), the camera looks, and the leg is repaired (A* in
the map's free space around the camera's obstacles); a viewpoint that stays out of reach is
skipped. At each viewpoint the vehicle settles within tolerance and takes the shot. Ground truth
is kept for the evaluation only; the navigator and the controllers never read it."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Optional

import numpy as np
from numpy.typing import NDArray
from tqdm.auto import tqdm

from dronument import _core
from dronument.control.loop import ClosedLoop, ClosedLoopResult
from dronument.control.references import ReferenceLimits
from dronument.map.localization_map import LocalizationMap, octree_of
from dronument.mission.planner import (
    MissionPlan,
    direct_leg_trajectory,
    fly_leg_trajectory,
    heading_of,
    landing_trajectory,
    takeoff_trajectory,
)
from dronument.mission.viewpoints import Viewpoint
from dronument.safety.status import OperatorCommand, SafetyAction
from dronument.sim.dynamics import WindField
from dronument.sim.flight import DepthCameraSettings, SensorConfig, WorldEffects
from dronument.sim.trajectory import FlightTrajectory
from dronument.sim.world import World

FloatArray = NDArray[np.float64]

#: The mission's depth camera: 160 x 120 pixels (a D435-class stream downscaled 4x) at 10 Hz:
#: 0.54 deg a pixel, so a 2 cm rope fills a pixel within 2 m.
MISSION_DEPTH = DepthCameraSettings(rate_hz=10.0, width=160, height=120)


def mission_sensors(base: SensorConfig = SensorConfig()) -> SensorConfig:
    """`base` with the mission's depth camera."""
    from dataclasses import replace

    return replace(base, depth=MISSION_DEPTH)


@dataclass(frozen=True)
class NavigationSettings:
    """Visibility-constrained navigation: the seen-space voxel, the free sphere around each
    point ahead that the camera must have seen, the clearance to what it saw, the check rate and
    horizons (unseen space this soon ahead, an obstacle this soon ahead), the look after a cut,
    repairs per leg, the deceleration of a cut, when the vehicle counts as settled for a shot,
    and the battery swap between sorties. An obstacle the camera has not hit for
    `obstacle_memory_s` is forgotten (unknown again, never free until seen free): people walk
    on, and a way they blocked opens once the camera sees it clear. When no way is found (people
    all around), the vehicle hovers, looking round, for up to `blocked_wait_s` (three times that
    for the way home) before the viewpoint is skipped. A supervisor's hold pauses the mission:
    after `hold_pause_s` of hovering the mission asks to resume, every second for up to
    `hold_wait_s` (the supervisor accepts once no cause demands the hold), `max_resumes` times
    per mission at most; a hold that stays, or any stronger reaction, ends the mission."""

    seen_resolution_m: float = 0.2
    seen_radius_m: float = 0.15
    obstacle_clearance_m: float = 1.0
    obstacle_memory_s: float = 20.0
    blocked_wait_s: float = 20.0
    mapped_surface_m: float = 0.3
    check_rate_hz: float = 10.0
    unseen_horizon_s: float = 1.5
    obstacle_horizon_s: float = 4.0
    look_s: float = 1.0
    braking_mps2: float = 2.0
    max_repairs: int = 6
    settle_tolerance_m: float = 0.12
    settle_speed_mps: float = 0.1
    settle_yaw_deg: float = 3.0
    settle_timeout_s: float = 6.0
    swap_s: float = 60.0
    hold_pause_s: float = 3.0
    hold_wait_s: float = 30.0
    max_resumes: int = 10

    def __post_init__(self) -> None:
        if self.check_rate_hz < 10.0:
            raise ValueError("the reference is checked at 10 Hz or more")
        for name in (
            "seen_resolution_m",
            "seen_radius_m",
            "obstacle_clearance_m",
            "obstacle_memory_s",
            "blocked_wait_s",
            "look_s",
            "hold_pause_s",
            "hold_wait_s",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"NavigationSettings.{name} must be positive")
        if not self.max_resumes >= 0:
            raise ValueError("NavigationSettings.max_resumes must be >= 0 (0: a hold ends it)")


@dataclass
class Shot:
    """One photograph: when, of what, the planned viewpoint, and the camera's pose in the map
    as the vehicle estimated it (what the record gives restorers) and as it truly was (for the
    evaluation)."""

    t_s: float
    viewpoint: Viewpoint
    technique: str
    p_cam_est_map: FloatArray
    yaw_est_rad: float
    p_cam_true_map: FloatArray
    yaw_true_rad: float
    pitch_rad: float
    settled: bool


@dataclass
class MissionRun:
    """A flown mission: the shots, the events (cuts, repairs, skips, sorties), each sortie's
    records, and how often the vehicle entered space the camera had not seen free."""

    plan: MissionPlan
    seed: int
    shots: list[Shot]
    events: list[dict[str, Any]]
    results: list[ClosedLoopResult]  #: one per sortie
    skipped: list[str]
    aborted: Optional[str]
    unseen_entries: int
    seconds: float
    seen_free_voxels: int
    seen_obstacle_voxels: int
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def result(self) -> ClosedLoopResult:
        """The last sortie's records."""
        return self.results[-1]

    @property
    def flight_s(self) -> float:
        """Time in the air and on the floor between takeoff and touchdown, over the sorties."""
        return float(sum(r.t_s[-1] - r.t_s[0] for r in self.results if len(r)))

    @property
    def collided(self) -> bool:
        return any(r.collision is not None for r in self.results)

    @property
    def landed(self) -> bool:
        return bool(self.results) and all(r.end.label == "touchdown" for r in self.results)

    @property
    def p_true_map(self) -> FloatArray:
        return np.vstack([np.asarray(r.p_true_map) for r in self.results])

    @property
    def fused_rmse_m(self) -> float:
        e = np.concatenate([np.asarray(r.fused_error_m) for r in self.results])
        return float(np.sqrt(np.mean(e**2))) if len(e) else float("nan")


def stop_trajectory(
    p0: FloatArray, v0: FloatArray, yaw: float, accel_mps2: float, t0_s: float, hold_s: float
) -> FlightTrajectory:
    """From (p0, v0) to rest along v0 (a quintic: the start's velocity, rest at the end, peak
    deceleration `accel_mps2`, 0.71 v0^2 / a travelled), then a hover of `hold_s`."""
    speed = float(np.linalg.norm(v0))
    # x(tau) = p0 + v0 T g(tau), g' = 1 - 6 tau^2 + 8 tau^3 - 3 tau^4: the start's velocity
    # and zero acceleration, rest with zero acceleration and jerk at tau = 1; |g''| peaks at
    # 16/9 (tau = 1/3), so T = 16/9 |v0| / a keeps the deceleration within a.
    T = max(16.0 / 9.0 * speed / accel_mps2, 0.3)
    n = max(int(T * 200), 2)
    tau = np.linspace(0.0, 1.0, n)
    s = tau - 2 * tau**3 + 2 * tau**4 - 0.6 * tau**5
    ds = 1 - 6 * tau**2 + 8 * tau**3 - 3 * tau**4
    dds = -12 * tau + 24 * tau**2 - 12 * tau**3
    p = p0 + np.outer(s, v0) * T
    v = np.outer(ds, v0)
    a = np.outer(dds, v0) / T
    m = max(int(hold_s * 100), 2)
    th = T + np.arange(1, m + 1) * 0.01
    t = np.r_[tau * T, th] + t0_s
    P = np.vstack([p, np.repeat(p[-1:], m, axis=0)])
    V = np.vstack([v, np.zeros((m, 3))])
    A = np.vstack([a, np.zeros((m, 3))])
    return FlightTrajectory(t, P, V, A, np.full(len(t), yaw))


def _sample(traj: FlightTrajectory, t: FloatArray) -> FloatArray:
    return np.stack([np.interp(t, traj.t_s, traj.p_world[:, k]) for k in range(3)], axis=1)


class MissionFlight:
    """Fly `plan` in `world` (the truth the sensors see, with `effects` and `wind`) with the
    localization on `lmap` in the loop (see the module's doc)."""

    def __init__(
        self,
        world: World,
        lmap: LocalizationMap,
        plan: MissionPlan,
        seed: int = 0,
        effects: WorldEffects = WorldEffects(),
        wind: Optional[WindField] = None,
        navigation: NavigationSettings = NavigationSettings(),
        sensors: Optional[SensorConfig] = None,
        limits: ReferenceLimits = ReferenceLimits(),
        **loop_options: Any,
    ):
        self.plan, self.nav, self.seed = plan, navigation, int(seed)
        self.sensors = mission_sensors() if sensors is None else sensors
        if self.sensors.depth.rate_hz <= 0:
            raise ValueError("visibility-constrained navigation needs the front depth camera")
        self._loop_args = (world, lmap)
        self._loop_kwargs = dict(
            sensors=self.sensors,
            effects=effects,
            wind=wind,
            seed=seed,
            limits=limits,
            **loop_options,
        )
        self.loop = self._new_loop(0, 0.0)
        free = plan.free_space
        nz, ny, nx = free.shape_zyx
        scale = free.resolution_m / navigation.seen_resolution_m
        self.seen = _core.SeenSpace(
            free.min_corner_m,
            (int(math.ceil(nx * scale)), int(math.ceil(ny * scale)), int(math.ceil(nz * scale))),
            navigation.seen_resolution_m,
            free_range_m=5.0,
            clear_range_m=1.5,
            min_range_m=self.sensors.depth.min_range_m,
            obstacle_memory_s=navigation.obstacle_memory_s,
        )
        octree = octree_of(lmap)
        self._df, self._df_origin = octree.distance_field()
        self._df_res = octree.resolution_m
        self._frame_stamp = -math.inf
        self.events: list[dict[str, Any]] = []
        self.shots: list[Shot] = []
        self.skipped: list[str] = []
        self._unseen_at = np.zeros(3)
        self._resumes = 0
        self._resumed = False  # a hold was resumed: the leg flown is cut and repaired

    # --- the loop -------------------------------------------------------------------------

    def _new_loop(self, sortie: int, t0_s: float) -> ClosedLoop:
        """The closed loop of one sortie (a fresh battery), its clock from `t0_s`."""
        ref = self.plan.references[sortie]
        shifted = FlightTrajectory(
            ref.t_s - ref.t_s[0] + t0_s, ref.p_world, ref.v_world, ref.a_world, ref.yaw_rad
        )
        return ClosedLoop(*self._loop_args, shifted, **self._loop_kwargs)

    def _last(self) -> dict[str, Any]:
        n = int(self.loop._loop.record_count)
        cols = self.loop._loop.records(max(n - 1, 0))
        return {k: np.asarray(v)[-1] for k, v in cols.items()} if n else {}

    def _set(self, traj: FlightTrajectory) -> None:
        self.loop._loop.set_mission(traj.native())

    def _mapped(self, p: FloatArray) -> NDArray[np.bool_]:
        """Points within `mapped_surface_m` of a surface the map has (or outside the map)."""
        ijk = np.floor((p - self._df_origin) / self._df_res).astype(np.int64)
        nz, ny, nx = self._df.shape
        inside = (ijk >= 0).all(axis=1) & (ijk[:, 0] < nx) & (ijk[:, 1] < ny) & (ijk[:, 2] < nz)
        ijk = np.where(inside[:, None], ijk, 0)
        d = self._df[ijk[:, 2], ijk[:, 1], ijk[:, 0]]
        return ~inside | (d <= self.nav.mapped_surface_m)

    def _integrate(self) -> None:
        frame = self.loop._loop.depth_frame()
        stamp = float(frame["stamp_s"])
        if not math.isfinite(stamp) or stamp <= self._frame_stamp:
            return
        self._frame_stamp = stamp
        origin = np.asarray(frame["origin_m"], np.float64)
        dirs = np.asarray(frame["directions"], np.float64)
        ranges = np.asarray(frame["range_m"], np.float64)
        supported = np.asarray(frame["supported"], bool).copy()
        hit = np.isfinite(ranges)
        if hit.any():
            ends = origin + dirs[hit] * ranges[hit, None]
            # Surfaces the map has are the map's business; the seen space keeps the others.
            supported[np.flatnonzero(hit)[self._mapped(ends)]] = False
        self.seen.integrate(
            stamp, origin, dirs, ranges, supported.astype(np.uint8), self._free_rays(len(dirs))
        )

    def _free_rays(self, n: int) -> NDArray[np.uint8]:
        """Every other pixel of every other row walks free space (at the free range, 1.1 deg
        apart: 10 cm, every 0.2 m voxel still crossed); every pixel's return is a hit."""
        if getattr(self, "_frees", None) is None or len(self._frees) != n:
            w, h = self.sensors.depth.width, self.sensors.depth.height
            if w * h != n:
                self._frees = np.ones(n, np.uint8)
            else:
                uu, vv = np.meshgrid(np.arange(w), np.arange(h))
                self._frees = ((uu % 2 == 0) & (vv % 2 == 0)).ravel().astype(np.uint8)
        return self._frees

    def _tick(self) -> None:
        self.loop._loop.run_until(self.loop.t_s + 1.0 / self.nav.check_rate_hz)
        self._integrate()

    def _halted(self) -> Optional[str]:
        if self.loop.ended:
            return f"flight ended: {self.loop.end.label}"
        reaction = self.loop.reaction
        if reaction == SafetyAction.HOLD and self._resumed_after_hold():
            return None
        reaction = self.loop.reaction
        if reaction not in (SafetyAction.NONE, SafetyAction.WARN):
            causes = ", ".join(self.loop.safety_causes()) or "no cause"
            return f"supervisor: {reaction.label} ({causes})"
        return None

    def _resumed_after_hold(self) -> bool:
        """A hold pauses the mission (a person walked up to the vehicle): hover for `hold_pause_s`
        while the camera looks, then ask the supervisor to resume every second (it accepts only
        once no active cause demands a hold) for up to `hold_wait_s`; at most `max_resumes` per
        mission. Whether the mission resumed (the 10 Hz checks then judge the way ahead anew)."""
        if self._resumes >= self.nav.max_resumes:
            return False
        t_hold = self.loop.t_s
        causes = ", ".join(self.loop.safety_causes()) or "no cause"
        self.events.append({"t_s": round(t_hold, 2), "event": "hold", "cause": causes})
        ask_at = t_hold + self.nav.hold_pause_s
        while self.loop.t_s < t_hold + self.nav.hold_wait_s - 1e-9:
            self._tick()
            if self.loop.ended or self.loop.reaction > SafetyAction.HOLD:
                return False
            if self.loop.t_s >= ask_at - 1e-9:
                ask_at += 1.0
                self.loop.command(OperatorCommand.AUTONOMOUS)
                self._tick()
                if self.loop.reaction in (SafetyAction.NONE, SafetyAction.WARN):
                    self._resumes += 1
                    self._resumed = True
                    self.events.append({"t_s": round(self.loop.t_s, 2), "event": "resume"})
                    return True
        return False

    def _verdict(self, traj: FlightTrajectory) -> Optional[str]:
        """'obstacle' or 'unseen' when the trajectory ahead fails its check, else None."""
        t = self.loop.t_s
        end = min(t + self.nav.obstacle_horizon_s, traj.t_s[-1])
        if end <= t:
            return None
        ts = np.arange(t, end, 0.1)
        p = _sample(traj, ts)
        moving = np.linalg.norm(p - p[0], axis=1) > 0.1
        if not moving.any():
            return None
        d = np.asarray(self.seen.obstacle_distance(p[moving], self.nav.obstacle_clearance_m))
        if (d < self.nav.obstacle_clearance_m).any():
            return "obstacle"
        # Unseen space soon ahead, where the heading already looks (during a turn in place the
        # camera has not yet turned to what comes next: that is judged once it has).
        yaw_now = float(self._last().get("yaw_ref_rad", 0.0))
        yaw_at = np.interp(ts, traj.t_s, traj.yaw_rad)
        facing = np.abs(np.remainder(yaw_at - yaw_now + np.pi, 2 * np.pi) - np.pi) < np.radians(20)
        soon = moving & facing & (ts - t <= self.nav.unseen_horizon_s)
        if soon.any():
            ok = np.asarray(self.seen.seen_free(p[soon], self.nav.seen_radius_m), bool)
            if not ok.all():
                self._unseen_at = p[soon][~ok][0]
                return "unseen"
        return None

    def _run_for(self, seconds: float) -> Optional[str]:
        t_end = self.loop.t_s + seconds
        while self.loop.t_s < t_end - 1e-9:
            self._tick()
            halted = self._halted()
            if halted:
                return halted
        return None

    def _already_seen(self, waypoints: FloatArray) -> bool:
        """Whether every point of the way (5 cm apart) is seen free and clear of what the
        camera saw."""
        pts = [waypoints[0][None]]
        for a, b in zip(waypoints[:-1], waypoints[1:]):
            n = max(int(np.ceil(np.linalg.norm(b - a) / 0.05)), 1)
            pts.append(a + np.outer(np.arange(1, n + 1) / n, b - a))
        p = np.vstack(pts)
        if not np.asarray(self.seen.seen_free(p, self.nav.seen_radius_m), bool).all():
            return False
        d = np.asarray(self.seen.obstacle_distance(p, self.nav.obstacle_clearance_m))
        return bool((d >= self.nav.obstacle_clearance_m).all())

    def _unmapped_obstacles(self) -> FloatArray:
        return np.asarray(self.seen.occupied_centres(), np.float64).reshape(-1, 3)

    # --- a leg ------------------------------------------------------------------------------

    def _way_to(self, goal: FloatArray, wait_s: float) -> tuple[FloatArray, Optional[str]]:
        """A way from where the vehicle is to `goal` around what the camera saw; while none is
        found, hover and turn a quarter round every few seconds (the camera looks about, people
        walk on and are forgotten) for up to `wait_s`. (way or an empty one, halt reason)."""
        t_end = self.loop.t_s + wait_s
        waited = False
        while True:
            here = np.asarray(self._last()["p_ref_map"], np.float64)
            way = self.plan.free_space.path(
                here, goal, self._unmapped_obstacles(), self.nav.obstacle_clearance_m + 0.1
            )
            if len(way) or self.loop.t_s >= t_end - 1e-9:
                return way, None
            if not waited:
                self.events.append({"t_s": round(self.loop.t_s, 2), "event": "wait"})
                waited = True
            yaw = float(self._last()["yaw_ref_rad"])
            turn = fly_leg_trajectory(
                np.array([here, here]),
                yaw,
                yaw + 0.5 * math.pi,
                self.plan.settings,
                0.0,
                self.loop.t_s,
            )
            self._set(turn)
            halted = self._run_for(turn.duration_s + self.nav.look_s)
            if halted:
                return np.zeros((0, 3)), halted

    def _fly_leg(
        self, waypoints: FloatArray, yaw_end: float, hover_s: float, home: bool = False
    ) -> str:
        """'done', 'unreachable' or the reason the mission halted."""
        goal = waypoints[-1]
        last = self._last()
        yaw = float(last.get("yaw_ref_rad", 0.0))
        if self._already_seen(waypoints):
            # The camera has seen all of this way free: no need to look along it first.
            traj = direct_leg_trajectory(
                waypoints, yaw, yaw_end, self.plan.settings, hover_s, self.loop.t_s
            )
        else:
            traj = fly_leg_trajectory(
                waypoints, yaw, yaw_end, self.plan.settings, hover_s, self.loop.t_s
            )
        self._set(traj)
        self._resumed = False
        repairs = 0
        while True:
            halted = self._halted()
            if halted:
                return halted
            if not self._resumed and self.loop.t_s >= traj.t_s[-1] - 1e-9:
                return "done"
            self._tick()
            verdict = "obstacle" if self._resumed else self._verdict(traj)
            self._resumed = False
            if verdict is None:
                continue
            # Cut: stop smoothly, look (turned towards what was not seen), repair the way from
            # where the vehicle stopped.
            last = self._last()
            here_ref = np.asarray(last["p_ref_map"], np.float64)
            yaw_ref = float(last["yaw_ref_rad"])
            stop = stop_trajectory(
                here_ref,
                np.asarray(last["v_ref"], np.float64),
                yaw_ref,
                self.nav.braking_mps2,
                self.loop.t_s,
                hold_s=60.0,
            )
            self._set(stop)
            self.events.append(
                {
                    "t_s": round(self.loop.t_s, 2),
                    "event": "cut",
                    "reason": verdict,
                    "p_map": here_ref.round(2).tolist(),
                }
            )
            speed = float(np.linalg.norm(last["v_ref"]))
            braking = max(1.9 * speed / self.nav.braking_mps2, 0.3)
            halted = self._run_for(braking)
            if not halted and verdict == "unseen":
                still = np.asarray(self._last()["p_ref_map"], np.float64)
                halted = self._back_off(still, yaw_ref)
                still = np.asarray(self._last()["p_ref_map"], np.float64)
                look = heading_of(still, self._unseen_at, yaw_ref)
                turn = fly_leg_trajectory(
                    np.array([still, still]),
                    yaw_ref,
                    look,
                    self.plan.settings,
                    0.0,
                    self.loop.t_s,
                )
                self._set(turn)
                halted = self._run_for(turn.duration_s + self.nav.look_s)
            elif not halted:
                halted = self._run_for(self.nav.look_s)
            if halted:
                return halted
            repairs += 1
            if repairs > self.nav.max_repairs:
                return "unreachable"
            way, halted = self._way_to(goal, self.nav.blocked_wait_s * (3.0 if home else 1.0))
            if halted:
                return halted
            if len(way) == 0:
                return "unreachable"
            self.events.append(
                {
                    "t_s": round(self.loop.t_s, 2),
                    "event": "repair",
                    "waypoints": len(way),
                    "obstacle_voxels": int(self.seen.occupied_count),
                }
            )
            yaw = float(self._last()["yaw_ref_rad"])
            traj = fly_leg_trajectory(way, yaw, yaw_end, self.plan.settings, hover_s, self.loop.t_s)
            self._set(traj)

    def _back_off(self, here: FloatArray, yaw: float) -> Optional[str]:
        """Unseen space within the camera's blind zone (its minimum range ahead of the mount):
        back off along the heading's reverse through space seen free, so the camera sees it."""
        if np.linalg.norm(self._unseen_at - here) > 0.6:
            return None
        back = here - 0.5 * np.array([math.cos(yaw), math.sin(yaw), 0.0])
        path = here + np.outer(np.linspace(0.0, 1.0, 11), back - here)
        if not np.asarray(self.seen.seen_free(path, self.nav.seen_radius_m), bool).all():
            return None
        if not self.plan.free_space.segment_clear(here, back, limit_elevation=False):
            return None
        self.events.append({"t_s": round(self.loop.t_s, 2), "event": "back off"})
        step = direct_leg_trajectory(
            np.array([here, back]), yaw, yaw, self.plan.settings, 0.5, self.loop.t_s
        )
        self._set(step)
        return self._run_for(step.duration_s)

    def _settle_and_shoot(self, view: Viewpoint, technique: str) -> Optional[str]:
        tol, t0 = self.nav, self.loop.t_s
        settled = False
        while self.loop.t_s - t0 < tol.settle_timeout_s:
            last = self._last()
            err = np.linalg.norm(np.asarray(last["p_est_map"]) - view.p_body_map)
            speed = np.linalg.norm(np.asarray(last["v_est"]))
            yaw_err = abs(
                math.degrees(math.remainder(float(last["yaw_est_rad"]) - view.yaw_rad, math.tau))
            )
            if (
                err <= tol.settle_tolerance_m
                and speed <= tol.settle_speed_mps
                and yaw_err <= tol.settle_yaw_deg
            ):
                settled = True
                break
            halted = self._run_for(0.1)
            if halted:
                return halted
        last = self._last()
        cam = self.plan.camera
        self.shots.append(
            Shot(
                t_s=float(last["t_s"]),
                viewpoint=view,
                technique=technique,
                p_cam_est_map=cam.camera_position(
                    np.asarray(last["p_est_map"]), float(last["yaw_est_rad"])
                ),
                yaw_est_rad=float(last["yaw_est_rad"]),
                p_cam_true_map=cam.camera_position(
                    np.asarray(last["p_true_map"]), float(last["yaw_true_rad"])
                ),
                yaw_true_rad=float(last["yaw_true_rad"]),
                pitch_rad=view.pitch_rad,
                settled=settled,
            )
        )
        return None

    # --- the mission ----------------------------------------------------------------------

    def run(self, progress: bool = False) -> MissionRun:
        wall = time.perf_counter()
        plan = self.plan
        results: list[ClosedLoopResult] = []
        aborted: Optional[str] = None
        bar = tqdm(total=len(plan.legs), desc=f"mission seed {self.seed}", disable=not progress)
        for k, legs in enumerate(plan.sorties):
            if k > 0:
                # A fresh battery on the floor at home, then the next sortie.
                self.loop = self._new_loop(k, float(results[-1].t_s[-1]) + self.nav.swap_s)
                self.events.append({"t_s": round(self.loop.t_s, 2), "event": "sortie", "k": k + 1})
            aborted = self._fly_sortie(legs, bar)
            results.append(self.loop.result())
            if aborted:
                break
        bar.close()
        entries = sum(self.unseen_entries(r) for r in results)
        return MissionRun(
            plan=plan,
            seed=self.seed,
            shots=self.shots,
            events=self.events,
            results=results,
            skipped=self.skipped,
            aborted=aborted,
            unseen_entries=entries,
            seconds=time.perf_counter() - wall,
            seen_free_voxels=int(self.seen.free_count),
            seen_obstacle_voxels=int(self.seen.occupied_count),
        )

    def _fly_sortie(self, legs: list, bar: Any) -> Optional[str]:
        """Takeoff, the legs and their shots, the landing; the reason when it halted."""
        plan = self.plan
        t0 = self.loop.t_s
        column = np.linspace(plan.home_map, plan.column_top_map + [0, 0, 0.2], 14)
        # The takeoff column: the resting vehicle's own volume and the column over it that the
        # up rangefinder measures free before the motors start (a front camera cannot look up).
        self.seen.mark_free(column, 0.5, t0)
        first = legs[0].waypoints_map[-1] if legs else plan.column_top_map
        yaw = heading_of(plan.column_top_map, first, 0.0)
        self._set(takeoff_trajectory(plan.home_map, plan.column_top_map, yaw, t0))
        aborted = self._run_for(
            float(np.ceil(plan.settings.takeoff_column_m / 0.5 * 1.9 + 1.2)) + 1.0
        )
        # Viewpoints skipped on the way (a person standing there, a way blocked) are tried once
        # more before the way home, while the sortie's time allows: people move on.
        retry: list = []
        queue = [(leg, False) for leg in legs]
        while queue and not aborted:
            leg, retried = queue.pop(0)
            if leg.shot is None and retry:
                queue = (
                    [(again, True) for again in self._retries(retry, t0)] + [(leg, False)] + queue
                )
                retry = []
                continue
            if not retried:
                bar.update(1)
            view = leg.shot
            outcome = self._fly_to(leg)
            if outcome == "unreachable":
                self.events.append(
                    {
                        "t_s": round(self.loop.t_s, 2),
                        "event": "skip",
                        "object": view.object_name if view else "home",
                    }
                )
                if view is not None and not retried:
                    retry.append(leg)
                else:
                    self.skipped.append(view.object_name if view else "home")
                continue
            if outcome != "done":
                aborted = outcome
                break
            if view is not None:
                technique = plan.requirements[view.object_name].technique.label
                aborted = self._settle_and_shoot(view, technique)
        if aborted:
            return aborted
        here = np.asarray(self._last()["p_ref_map"], np.float64)
        if np.linalg.norm(here - plan.column_top_map) >= 0.3:
            return "the way home was not found"
        land = landing_trajectory(
            plan.column_top_map,
            plan.floor_z_map,
            float(self._last()["yaw_ref_rad"]),
            self.loop.t_s,
        )
        self._set(land)
        self.loop._loop.run_until(land.t_s[-1] + self.loop.landing_wait_s())
        if self.loop.end.label != "touchdown":
            return f"no touchdown at the end of the sortie: {self.loop.end.label}"
        return None

    def _fly_to(self, leg: Any) -> str:
        """Fly one leg ('done', 'unreachable' or the reason the mission halted); a fresh way
        from where the vehicle is when it is not at the leg's start."""
        plan, view = self.plan, leg.shot
        here = np.asarray(self._last()["p_ref_map"], np.float64)
        way = leg.waypoints_map.copy()
        if np.linalg.norm(way[0] - here) > 0.05:
            wait = self.nav.blocked_wait_s * (3.0 if view is None else 1.0)
            way, halted = self._way_to(leg.waypoints_map[-1], wait)
            if halted:
                return halted
            if len(way) == 0:
                return "unreachable"
        end_yaw = view.yaw_rad if view is not None else float(self._last()["yaw_ref_rad"])
        hover = plan.settings.settle_s if view is not None else 0.5
        return self._fly_leg(way, end_yaw, hover, home=view is None)

    def _retries(self, skipped: list, t0_s: float) -> list:
        """The skipped legs to fly once more, in order, as many as the sortie's time allows
        (there and home at the speed limit, twice over, with the settling), the rest skipped."""
        s = self.plan.settings
        here = np.asarray(self._last()["p_ref_map"], np.float64)
        home = self.plan.column_top_map
        spent = self.loop.t_s - t0_s
        out = []
        for leg in skipped:
            goal = leg.waypoints_map[-1]
            there = float(np.linalg.norm(goal - here) + np.linalg.norm(home - goal))
            need = 2.0 * there / s.speed_mps + s.settle_s + 10.0
            if spent + need <= s.max_sortie_s:
                out.append(leg)
                spent += need
                here = goal
                self.events.append(
                    {
                        "t_s": round(self.loop.t_s, 2),
                        "event": "retry",
                        "object": leg.shot.object_name,
                    }
                )
            else:
                self.skipped.append(leg.shot.object_name)
        return out

    def unseen_entries(self, result: ClosedLoopResult) -> int:
        """How often the true vehicle centre entered a seen-space voxel the camera had not seen
        free by then (the takeoff column counts as seen; on the floor nothing is counted)."""
        p = np.asarray(result.p_true_map, np.float64)
        if len(p) == 0:
            return 0
        t = np.asarray(result.t_s, np.float64)
        first = np.asarray(self.seen.first_free_s(p), np.float64)
        aloft = p[:, 2] > self.plan.home_map[2] + 0.05
        bad = aloft & (first > t + 1e-9)
        res = self.nav.seen_resolution_m
        cell = np.floor((p - self.plan.free_space.min_corner_m) / res).astype(np.int64)
        new_cell = np.r_[True, (np.diff(cell, axis=0) != 0).any(axis=1)]
        return int((bad & (new_cell | np.r_[True, ~bad[:-1]])).sum())
