# SPDX-License-Identifier: BSD-3-Clause
"""A documentation mission's plan: the viewpoints of every object, a tour over them (objects
ordered by nearest neighbour and improved by 2-opt on slope-aware way lengths; an object's own
viewpoints in serpentine order), the ways between them in the map's known free space, and the
desired trajectory the MPC tracker flies (stop-and-go minimum-jerk legs, the heading turned into
the flight direction before each leg, the shot's heading and gimbal pitch at each viewpoint).
A plan that fails a check raises :class:`PlanError` before anything flies."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from tqdm.auto import tqdm

from dronument.control.references import ReferenceLimits, check_reference, concatenate, landing
from dronument.map.localization_map import LocalizationMap, octree_of
from dronument.mission.camera import CameraModel, Requirement
from dronument.mission.free_space import FreeSpace
from dronument.mission.objects import ObjectOfInterest
from dronument.mission.viewpoints import PlanError, Viewpoint, ViewpointPlanner, object_overlap
from dronument.sim.trajectory import FlightTrajectory, plan

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FlightSettings:
    """How a mission flies: the vehicle centre's clearance to anything the map does not know
    free, the steepest climb (the front depth camera's half vertical field of view, 29 deg, less
    a margin), leg speed and acceleration, heading rate, the hover before a shot, the takeoff
    column, the longest planned sortie (a battery's flight with its reserve: a longer mission
    lands for a fresh battery and takes off again) and the height band."""

    clearance_m: float = 0.9
    max_elevation_deg: float = 20.0
    speed_mps: float = 0.8
    accel_mps2: float = 1.0
    yaw_rate_rps: float = 0.9
    settle_s: float = 1.5
    takeoff_column_m: float = 1.6
    max_sortie_s: float = 600.0
    min_height_m: float = -math.inf
    max_height_m: float = math.inf

    def __post_init__(self) -> None:
        for name in (
            "clearance_m",
            "speed_mps",
            "accel_mps2",
            "yaw_rate_rps",
            "takeoff_column_m",
            "max_sortie_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"FlightSettings.{name} must be positive, got {value}")
        if not 0 < self.max_elevation_deg < 90:
            raise ValueError("FlightSettings.max_elevation_deg must lie in (0, 90)")
        if not self.settle_s >= 0:
            raise ValueError("FlightSettings.settle_s must be >= 0")


@dataclass(frozen=True)
class Task:
    """Document `objects` as `requirement` asks."""

    objects: tuple[ObjectOfInterest, ...]
    requirement: Requirement = Requirement()


@dataclass
class Leg:
    """A way (body positions, map frame) ending at a viewpoint's shot (None: the way home)."""

    waypoints_map: FloatArray
    shot: Optional[Viewpoint]

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(np.diff(self.waypoints_map, axis=0), axis=1).sum())


@dataclass
class MissionPlan:
    """Everything a documentation mission flies (map frame)."""

    home_map: FloatArray  #: the vehicle at rest on the floor where it takes off and lands
    floor_z_map: float
    column_top_map: FloatArray  #: the top of the takeoff column
    legs: list[Leg]  #: every leg of every sortie, in order
    tasks: list[Task]
    viewpoints: dict[str, list[Viewpoint]]
    requirements: dict[str, Requirement]
    objects: dict[str, ObjectOfInterest]
    camera: CameraModel
    settings: FlightSettings
    planning_s: float
    free_space: FreeSpace = field(repr=False)
    #: per sortie: its legs (the last one home) and its desired trajectory, floor to floor
    sorties: list[list[Leg]] = field(default_factory=list, repr=False)
    references: list[FlightTrajectory] = field(default_factory=list, repr=False)

    @property
    def reference(self) -> FlightTrajectory:
        """The first sortie's desired trajectory."""
        return self.references[0]

    @property
    def planned_duration_s(self) -> float:
        return float(sum(r.duration_s for r in self.references))

    @property
    def tour_length_m(self) -> float:
        """Takeoff column, every leg and the landing column."""
        columns = 2.0 * self.settings.takeoff_column_m * max(len(self.sorties), 1)
        return columns + sum(leg.length_m for leg in self.legs)

    @property
    def lower_bound_s(self) -> float:
        """No mission of this tour is shorter than its length at the speed limit."""
        return self.tour_length_m / self.settings.speed_mps

    @property
    def shot_count(self) -> int:
        return sum(leg.shot is not None for leg in self.legs)

    def summary(self) -> dict[str, Any]:
        return {
            "objects": [
                {
                    **self.objects[name].describe(),
                    "requirement": self.requirements[name].to_dict(),
                    "viewpoints": len(views),
                    "planned_overlap_min": round(float(object_overlap(views).min()), 3),
                }
                for name, views in self.viewpoints.items()
            ],
            "shots": self.shot_count,
            "tour_length_m": round(self.tour_length_m, 2),
            "lower_bound_s": round(self.lower_bound_s, 1),
            "planned_duration_s": round(self.planned_duration_s, 1),
            "sorties": len(self.sorties),
            "planning_s": round(self.planning_s, 3),
            "home_map": self.home_map.round(3).tolist(),
        }


def heading_of(a: FloatArray, b: FloatArray, previous: float) -> float:
    d = b - a
    return math.atan2(d[1], d[0]) if math.hypot(d[0], d[1]) > 1e-3 else previous


def leg_trajectory(
    waypoints_map: FloatArray,
    yaw_from_rad: float,
    yaw_end_rad: float,
    settings: FlightSettings,
    hover_end_s: float,
    t0_s: float = 0.0,
) -> FlightTrajectory:
    """Stop-and-go along `waypoints_map`: at each waypoint the heading turns into the next
    segment's direction (the camera looks where the vehicle goes), then a minimum-jerk segment;
    at the end the heading turns to `yaw_end_rad` and the vehicle hovers `hover_end_s`."""
    wp = np.asarray(waypoints_map, np.float64)
    keep = [0] + [k for k in range(1, len(wp)) if np.linalg.norm(wp[k] - wp[k - 1]) > 1e-3]
    wp = wp[keep]
    if len(wp) == 1:
        wp = np.vstack([wp, wp + [0.0, 0.0, 1e-3]])
    yaws, heading = [], yaw_from_rad
    for k in range(len(wp) - 1):
        heading = heading_of(wp[k], wp[k + 1], heading)
        yaws.append(heading)
    yaws.append(yaw_end_rad)
    hover = [0.0] * (len(wp) - 1) + [hover_end_s]
    traj = plan(
        wp,
        settings.speed_mps,
        settings.accel_mps2,
        hover_s=hover,
        yaw_rad=np.unwrap(np.r_[yaw_from_rad, yaws])[1:],
        max_yaw_rate_rps=settings.yaw_rate_rps,
    )
    # The first hold turns from yaw_from_rad: plan() starts at yaw[0], so prepend the turn.
    yaw = traj.yaw_rad.copy()
    return FlightTrajectory(traj.t_s + t0_s, traj.p_world, traj.v_world, traj.a_world, yaw)


def _turn_then(
    wp: FloatArray, yaw_from: float, yaw_end: float, settings: FlightSettings, hover_end_s: float
) -> FlightTrajectory:
    """A turn in place from `yaw_from` into the first segment's heading, then the leg."""
    first = heading_of(wp[0], wp[-1] if len(wp) < 2 else wp[1], yaw_from)
    turn = plan(
        [wp[0], wp[0]],
        settings.speed_mps,
        settings.accel_mps2,
        hover_s=[0.0, 0.0],
        yaw_rad=[yaw_from, yaw_from + _wrap(first - yaw_from)],
        max_yaw_rate_rps=settings.yaw_rate_rps,
    )
    leg = leg_trajectory(wp, turn.yaw_rad[-1], yaw_end, settings, hover_end_s)
    return concatenate(turn, leg)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def fly_leg_trajectory(
    waypoints_map: FloatArray,
    yaw_from_rad: float,
    yaw_end_rad: float,
    settings: FlightSettings,
    hover_end_s: float,
    t0_s: float,
) -> FlightTrajectory:
    """The leg as flown: a turn into the way first, then the stop-and-go leg, from `t0_s`."""
    traj = _turn_then(
        np.asarray(waypoints_map, np.float64), yaw_from_rad, yaw_end_rad, settings, hover_end_s
    )
    return FlightTrajectory(
        traj.t_s - traj.t_s[0] + t0_s, traj.p_world, traj.v_world, traj.a_world, traj.yaw_rad
    )


def direct_leg_trajectory(
    waypoints_map: FloatArray,
    yaw_from_rad: float,
    yaw_end_rad: float,
    settings: FlightSettings,
    hover_end_s: float,
    t0_s: float,
) -> FlightTrajectory:
    """Stop-and-go along `waypoints_map` keeping the heading, then the turn to `yaw_end_rad`
    and the hover: for a way the camera has already seen free."""
    wp = np.asarray(waypoints_map, np.float64)
    keep = [0] + [k for k in range(1, len(wp)) if np.linalg.norm(wp[k] - wp[k - 1]) > 1e-3]
    wp = wp[keep]
    if len(wp) == 1:
        wp = np.vstack([wp, wp + [0.0, 0.0, 1e-3]])
    yaws = [yaw_from_rad] * (len(wp) - 1) + [yaw_from_rad + _wrap(yaw_end_rad - yaw_from_rad)]
    traj = plan(
        wp,
        settings.speed_mps,
        settings.accel_mps2,
        hover_s=[0.0] * (len(wp) - 1) + [hover_end_s],
        yaw_rad=yaws,
        max_yaw_rate_rps=settings.yaw_rate_rps,
    )
    return FlightTrajectory(traj.t_s + t0_s, traj.p_world, traj.v_world, traj.a_world, traj.yaw_rad)


def _order_objects(
    free: FreeSpace, start: FloatArray, sequences: list[list[Viewpoint]]
) -> list[list[Viewpoint]]:
    """Nearest-neighbour over the objects (either direction of each one's sequence), improved by
    2-opt; the tour returns to `start`."""
    if not sequences:
        return []
    est = free.estimate_length_m
    ends = [(s[0].p_body_map, s[-1].p_body_map) for s in sequences]
    left, here, order = set(range(len(sequences))), start, []
    while left:
        best = min(
            ((est(here, ends[i][r]), i, r) for i in left for r in (0, 1)), key=lambda c: c[0]
        )
        _, i, r = best
        order.append((i, r))
        left.remove(i)
        here = ends[i][1 - r]

    def entry(node: tuple[int, int]) -> FloatArray:
        return ends[node[0]][node[1]]

    def exit_(node: tuple[int, int]) -> FloatArray:
        return ends[node[0]][1 - node[1]]

    def cost(seq: list[tuple[int, int]]) -> float:
        c, p = 0.0, start
        for node in seq:
            c += est(p, entry(node))
            p = exit_(node)
        return c + est(p, start)

    improved, total = True, cost(order)
    while improved:
        improved = False
        for i in range(len(order) - 1):
            for j in range(i + 1, len(order)):
                cand = (
                    order[:i] + [(n, 1 - r) for n, r in reversed(order[i : j + 1])] + order[j + 1 :]
                )
                c = cost(cand)
                if c < total - 1e-6:
                    order, total, improved = cand, c, True
    return [sequences[i] if r == 0 else sequences[i][::-1] for i, r in order]


def default_home(lmap: LocalizationMap, free: FreeSpace, near_map: ArrayLike) -> FloatArray:
    """The floor spot nearest `near_map` (x, y) whose takeoff column's top is in the free
    space."""
    near = np.asarray(near_map, np.float64)
    for radius in np.arange(0.0, 6.01, 0.2):
        angles = np.linspace(0, 2 * np.pi, max(int(2 * np.pi * radius / 0.2), 1), endpoint=False)
        for a in angles:
            xy = near[:2] + radius * np.array([math.cos(a), math.sin(a)])
            z = lmap.ground_z(float(xy[0]), float(xy[1]))
            if free.clear(np.array([[xy[0], xy[1], z + 1.2]]))[0]:
                return np.array([xy[0], xy[1], z])
    raise PlanError(f"no floor spot within 6 m of {near.round(2).tolist()} has a clear column")


def plan_mission(
    lmap: LocalizationMap,
    tasks: Sequence[Task],
    home_floor_map: ArrayLike,
    camera: CameraModel = CameraModel(),
    settings: FlightSettings = FlightSettings(),
    rest_height_m: float = 0.2,
    limits: ReferenceLimits = ReferenceLimits(),
    progress: bool = False,
) -> MissionPlan:
    """Plan a documentation mission on the prepared map (never the world): viewpoints for every
    object of every task, the tour, the ways and the desired trajectory from the floor at
    `home_floor_map` back to it. PlanError names what cannot be done."""
    t0 = time.perf_counter()
    if not tasks or not any(task.objects for task in tasks):
        raise PlanError("a mission needs at least one object to document")
    names = [o.name for task in tasks for o in task.objects]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise PlanError(f"objects named twice: {dup}")
    octree = octree_of(lmap)
    free = FreeSpace(
        octree,
        settings.clearance_m,
        settings.max_elevation_deg,
        settings.min_height_m,
        settings.max_height_m,
    )
    home = np.asarray(home_floor_map, np.float64).reshape(-1)
    if home.shape != (3,) or not np.isfinite(home).all():
        raise PlanError(f"home_floor_map must be 3 finite coordinates, got {home_floor_map!r}")
    floor_z = lmap.ground_z(float(home[0]), float(home[1]))
    rest = np.array([home[0], home[1], floor_z + rest_height_m])
    top = rest + [0.0, 0.0, settings.takeoff_column_m]
    if not free.clear(top[None])[0]:
        raise PlanError(
            f"the takeoff column over {home[:2].round(2).tolist()} does not reach free space "
            f"with {settings.clearance_m} m clearance at {top[2]:.2f} m: take off elsewhere"
        )
    planner = ViewpointPlanner(camera, free, octree)
    viewpoints: dict[str, list[Viewpoint]] = {}
    requirements: dict[str, Requirement] = {}
    objects: dict[str, ObjectOfInterest] = {}
    items = [(o, task.requirement) for task in tasks for o in task.objects]
    for obj, req in tqdm(items, desc="viewpoints", disable=not progress):
        viewpoints[obj.name] = planner.plan(obj, req)
        requirements[obj.name], objects[obj.name] = req, obj
    sequences = _order_objects(free, top, list(viewpoints.values()))
    views = [view for seq in sequences for view in seq]
    sorties = _split_sorties(free, top, rest, floor_z, views, settings)
    references = []
    for k, legs_k in enumerate(sorties):
        reference = mission_reference(rest, top, floor_z, legs_k, settings)
        try:
            check_reference(reference, octree, limits)
        except ValueError as error:
            raise PlanError(f"sortie {k + 1}'s trajectory fails its check: {error}") from None
        references.append(reference)
    return MissionPlan(
        home_map=rest,
        floor_z_map=floor_z,
        column_top_map=top,
        legs=[leg for legs_k in sorties for leg in legs_k],
        tasks=list(tasks),
        viewpoints=viewpoints,
        requirements=requirements,
        objects=objects,
        camera=camera,
        settings=settings,
        planning_s=time.perf_counter() - t0,
        free_space=free,
        sorties=sorties,
        references=references,
    )


def _way(free: FreeSpace, a: FloatArray, b: FloatArray, what: str) -> FloatArray:
    way = free.path(a, b)
    if len(way) == 0:
        raise PlanError(
            f"no way in known free space from {a.round(2).tolist()} to {what} at "
            f"{b.round(2).tolist()}"
        )
    return way


def _split_sorties(
    free: FreeSpace,
    top: FloatArray,
    rest: FloatArray,
    floor_z: float,
    views: list[Viewpoint],
    settings: FlightSettings,
) -> list[list[Leg]]:
    """The tour cut into sorties of at most `max_sortie_s` planned time each (takeoff, legs,
    the way home and the landing): a viewpoint joins the sortie when the way home from it still
    fits, by the slope-aware length at the stop-and-go pace."""
    column_s = takeoff_trajectory(rest, top, 0.0, 0.0).duration_s
    landing_s = landing_trajectory(top, floor_z, 0.0, 0.0).duration_s

    def home_s(p: FloatArray) -> float:
        # Stop-and-go ways run at about half the peak speed, plus two turns in place.
        length = free.estimate_length_m(p, top)
        return 2.0 * length / settings.speed_mps + 2.0 * 1.875 * math.pi / settings.yaw_rate_rps

    def leg_of(here: FloatArray, yaw: float, view: Viewpoint) -> tuple[Leg, float]:
        way = _way(free, here, view.p_body_map, f"the viewpoint of {view.object_name!r}")
        return Leg(way, view), _turn_then(
            way, yaw, view.yaw_rad, settings, settings.settle_s
        ).duration_s

    def home_leg(legs: list[Leg]) -> tuple[Leg, float]:
        last = legs[-1].shot
        here = top if last is None else last.p_body_map
        way = _way(free, here, top, "home")
        yaw = 0.0 if last is None else last.yaw_rad
        return Leg(way, None), _turn_then(way, yaw, yaw, settings, 0.5).duration_s

    sorties: list[list[Leg]] = []
    i = 0
    while i < len(views):
        legs: list[Leg] = []
        times: list[float] = []
        here, yaw, spent = top, 0.0, column_s
        while i < len(views):
            leg, leg_s = leg_of(here, yaw, views[i])
            if (
                legs
                and spent + leg_s + home_s(views[i].p_body_map) + landing_s > settings.max_sortie_s
            ):
                break
            legs.append(leg)
            times.append(leg_s)
            here, yaw, spent, i = views[i].p_body_map, views[i].yaw_rad, spent + leg_s, i + 1
        # The estimate of the way home may fall short: give viewpoints back until it fits.
        home, back_s = home_leg(legs)
        while len(legs) > 1 and spent + back_s + landing_s > settings.max_sortie_s:
            legs.pop()
            spent -= times.pop()
            i -= 1
            home, back_s = home_leg(legs)
        if spent + back_s + landing_s > settings.max_sortie_s:
            view = legs[0].shot
            raise PlanError(
                f"the viewpoint of {view.object_name!r} at {view.p_body_map.round(2).tolist()} "
                f"is farther than a sortie of {settings.max_sortie_s:.0f} s flies there and back"
            )
        sorties.append(legs + [home])
    if not sorties:
        raise PlanError("a mission needs at least one viewpoint")
    return sorties


def takeoff_trajectory(
    rest: FloatArray, top: FloatArray, yaw: float, t0_s: float
) -> FlightTrajectory:
    traj = plan([rest, top], 0.5, 0.5, hover_s=[0.0, 1.0], yaw_rad=yaw)
    return FlightTrajectory(traj.t_s + t0_s, traj.p_world, traj.v_world, traj.a_world, traj.yaw_rad)


def landing_trajectory(
    top: FloatArray, floor_z: float, yaw: float, t0_s: float
) -> FlightTrajectory:
    traj = landing(top, floor_z, yaw_rad=yaw)
    return FlightTrajectory(traj.t_s + t0_s, traj.p_world, traj.v_world, traj.a_world, traj.yaw_rad)


def mission_reference(
    rest: FloatArray, top: FloatArray, floor_z: float, legs: list[Leg], settings: FlightSettings
) -> FlightTrajectory:
    """The whole plan as one desired trajectory (what is checked before flight)."""
    yaw = heading_of(top, legs[0].waypoints_map[-1], 0.0) if legs else 0.0
    parts = [takeoff_trajectory(rest, top, yaw, 0.0)]
    for leg in legs:
        end_yaw = leg.shot.yaw_rad if leg.shot is not None else float(parts[-1].yaw_rad[-1])
        hover = settings.settle_s if leg.shot is not None else 0.5
        parts.append(
            _turn_then(leg.waypoints_map, float(parts[-1].yaw_rad[-1]), end_yaw, settings, hover)
        )
    parts.append(landing_trajectory(top, floor_z, float(parts[-1].yaw_rad[-1]), 0.0))
    return concatenate(*parts, tolerance_m=0.02)
