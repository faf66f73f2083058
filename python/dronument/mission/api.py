# SPDX-License-Identifier: BSD-3-Clause
"""The mission API: a short script that reads like the task,

    mission = Mission.in_church()
    mission.takeoff().document("vault fresco centre", "retable", gsd_mm_per_px=1.0)
    mission.document("statue 1", technique="reconstruction").land()
    run = mission.fly(seed=3, people=4)

and the same as a YAML spec (:func:`load_spec`): `world`, `home_map`, `camera`, `flight` and
`tasks` (each a technique, its requirements and its objects: names from the world's default set
or shapes given by coordinates)."""

from __future__ import annotations

import functools
from dataclasses import fields, replace
from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np
from numpy.typing import ArrayLike

from dronument.map.localization_map import LocalizationMap
from dronument.mission.camera import CameraModel, Light, Requirement, Technique
from dronument.mission.navigator import MissionFlight, MissionRun, NavigationSettings
from dronument.mission.objects import ObjectOfInterest, church_objects, cylindrical, planar
from dronument.mission.planner import FlightSettings, MissionPlan, Task, default_home, plan_mission
from dronument.mission.viewpoints import PlanError

#: Where the vehicle takes off in the church by default (world frame, x y): the crossing before
#: the altar steps, clear of the pews.
CHURCH_HOME_XY = (27.5, 0.0)


@functools.lru_cache(maxsize=2)
def _church(seed: int):
    from dronument.eval.experiments import church_survey_map
    from dronument.sim.world import ChurchParams, church

    world = church(ChurchParams(seed=seed))
    return world, church_survey_map(world)


class Mission:
    """A documentation mission on a prepared map `lmap` (the map frame), taking off from and
    landing at `home_floor_map` (a floor point; None: the world's default), with the objects it
    knows by name in `catalogue`; `world` (the simulated truth) is needed to fly and evaluate."""

    def __init__(
        self,
        lmap: LocalizationMap,
        home_floor_map: Optional[ArrayLike] = None,
        catalogue: Sequence[ObjectOfInterest] = (),
        world: Any = None,
        camera: CameraModel = CameraModel(),
        flight: FlightSettings = FlightSettings(),
        navigation: NavigationSettings = NavigationSettings(),
    ):
        if not isinstance(lmap, LocalizationMap):
            raise ValueError("a mission plans on a prepared LocalizationMap (prepare_map)")
        self.lmap, self.world = lmap, world
        self.catalogue = {o.name: o for o in catalogue}
        self.camera, self.flight, self.navigation = camera, flight, navigation
        self.home_floor_map = None if home_floor_map is None else np.asarray(home_floor_map, float)
        self.tasks: list[Task] = []
        self._state = "new"
        self._plan: Optional[MissionPlan] = None

    @classmethod
    def in_church(cls, seed: int = 0, **options: Any) -> "Mission":
        """A mission in the procedural church (world `seed`), on the map of its simulated survey,
        knowing the church's default objects (:func:`church_objects`)."""
        world, lmap = _church(int(seed))
        shift = np.asarray(lmap.origin_shift_m, np.float64)
        home = options.pop("home_floor_map", None)
        if home is None:
            home = np.array([*CHURCH_HOME_XY, 0.0]) - shift
        return cls(lmap, home, church_objects(world, shift), world, **options)

    # --- the script -----------------------------------------------------------------------

    def takeoff(self, at_map: Optional[ArrayLike] = None) -> "Mission":
        """Start the mission (from `at_map`, a floor point, when given)."""
        if self._state != "new":
            raise ValueError("takeoff() comes first, once")
        if at_map is not None:
            self.home_floor_map = np.asarray(at_map, np.float64)
        self._state = "flying"
        return self

    def document(
        self,
        *objects: Union[str, ObjectOfInterest],
        technique: Union[Technique, str] = Technique.PHOTOGRAMMETRY,
        gsd_mm_per_px: float = 1.0,
        max_incidence_deg: float = 30.0,
        overlap: Optional[float] = None,
        standoff_m: Optional[float] = None,
    ) -> "Mission":
        """Document these objects (names from the catalogue, or objects) with this technique."""
        if self._state == "new":
            self.takeoff()
        if self._state != "flying":
            raise ValueError("document() belongs between takeoff() and land()")
        if not objects:
            raise ValueError("document() needs at least one object")
        picked = []
        for o in objects:
            if isinstance(o, ObjectOfInterest):
                picked.append(o)
            elif o in self.catalogue:
                picked.append(self.catalogue[o])
            else:
                raise ValueError(f"unknown object {o!r}; known: {sorted(self.catalogue)}")
        req = Requirement(
            Technique.parse(technique), gsd_mm_per_px, max_incidence_deg, overlap, standoff_m
        )
        self.tasks.append(Task(tuple(picked), req))
        self._plan = None
        return self

    def land(self) -> "Mission":
        if self._state != "flying":
            raise ValueError("land() ends a mission that took off")
        self._state = "landed"
        return self

    # --- plan and fly ---------------------------------------------------------------------

    def home(self) -> np.ndarray:
        if self.home_floor_map is not None:
            return self.home_floor_map
        from dronument.map.localization_map import octree_of
        from dronument.mission.free_space import FreeSpace

        free = FreeSpace(octree_of(self.lmap), self.flight.clearance_m)
        return default_home(self.lmap, free, self.lmap.points_m.mean(axis=0))

    def plan(self, progress: bool = False) -> MissionPlan:
        """The checked plan (PlanError with the reason when it cannot be flown)."""
        if self._plan is None:
            self._plan = plan_mission(
                self.lmap, self.tasks, self.home(), self.camera, self.flight, progress=progress
            )
        return self._plan

    def fly(
        self,
        seed: int = 0,
        people: int = 0,
        gust_mps: float = 0.0,
        progress: bool = False,
        **loop_options: Any,
    ) -> MissionRun:
        """Plan (if not yet) and fly in the world with `people` walking the nave and stack-effect
        gusts; the sensors and the localizer draw from `seed`."""
        if self.world is None:
            raise ValueError("flying needs the world the sensors see (Mission(world=...))")
        if self._state == "flying":
            self.land()
        plan = self.plan(progress)
        from dronument.eval.closed_loop import nave_walkers
        from dronument.sim.dynamics import WindField
        from dronument.sim.flight import WorldEffects

        shift = np.asarray(self.lmap.origin_shift_m, np.float64)
        effects = WorldEffects(walkers=nave_walkers(people, seed, [plan.home_map[:2] + shift[:2]]))
        wind = (
            WindField.church_stack_effect(gust_sigma_mps=gust_mps, seed=seed)
            if gust_mps > 0
            else None
        )
        flight = MissionFlight(
            self.world, self.lmap, plan, seed, effects, wind, self.navigation, **loop_options
        )
        return flight.run(progress=progress)

    # --- specs ----------------------------------------------------------------------------

    def to_spec(self) -> dict[str, Any]:
        return {
            "home_map": None if self.home_floor_map is None else self.home_floor_map.tolist(),
            "tasks": [
                {**t.requirement.to_dict(), "objects": [o.name for o in t.objects]}
                for t in self.tasks
            ],
        }


def default_spec_path() -> Path:
    return Path(__file__).with_name("data") / "church.yaml"


def load_spec(path: Union[str, Path]) -> dict[str, Any]:
    """A mission spec from YAML (FileNotFoundError / ValueError naming the file)."""
    import yaml

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"mission spec {p} not found (the default: {default_spec_path()})")
    try:
        data = yaml.safe_load(p.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise ValueError(f"mission spec {p}: not valid YAML ({error})") from None
    if not isinstance(data, dict):
        raise ValueError(f"mission spec {p}: a mapping with 'tasks' is expected")
    return data


def _dataclass_from(cls: Any, data: Any, what: str) -> Any:
    if data is None:
        return cls()
    if not isinstance(data, dict):
        raise ValueError(f"{what} must be a mapping")
    known = {f.name for f in fields(cls)}
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"unknown {what} keys {sorted(unknown)}; known: {sorted(known)}")
    data = dict(data)
    if cls is CameraModel and isinstance(data.get("light"), dict):
        data["light"] = Light(**data["light"])
    if cls is CameraModel and "mount_m" in data:
        data["mount_m"] = tuple(float(x) for x in data["mount_m"])
    return cls(**data)


def _object_from(entry: Any, catalogue: dict[str, ObjectOfInterest]) -> ObjectOfInterest:
    if isinstance(entry, str):
        if entry not in catalogue:
            raise ValueError(f"unknown object {entry!r}; known: {sorted(catalogue)}")
        return catalogue[entry]
    if not isinstance(entry, dict) or "name" not in entry:
        raise ValueError(f"an object is a name or a mapping with 'name' and a shape, got {entry!r}")
    shapes = [k for k in ("plane", "cylinder") if k in entry]
    if len(shapes) != 1 or set(entry) - {"name", "plane", "cylinder"}:
        raise ValueError(f"object {entry['name']!r}: give exactly one of 'plane' or 'cylinder'")
    args = entry[shapes[0]]
    if not isinstance(args, dict):
        raise ValueError(f"object {entry['name']!r}: its {shapes[0]} must be a mapping")
    try:
        if shapes[0] == "plane":
            return planar(entry["name"], **args)
        args = dict(args)
        for key in ("span_m", "angles_deg"):
            if key in args:
                args[key] = tuple(args[key])
        return cylindrical(entry["name"], **args)
    except TypeError as error:
        raise ValueError(f"object {entry['name']!r}: {error}") from None


def mission_from_spec(data: dict[str, Any]) -> Mission:
    """A Mission from a spec mapping (see the module's doc)."""
    known = {
        "name",
        "world",
        "world_seed",
        "home_map",
        "camera",
        "flight",
        "navigation",
        "tasks",
        "fly",
    }
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"unknown mission keys {sorted(unknown)}; known: {sorted(known)}")
    world = data.get("world", "church")
    if world != "church":
        raise ValueError(f"world must be 'church' (the simulated one), got {world!r}")
    options = {
        "camera": _dataclass_from(CameraModel, data.get("camera"), "camera"),
        "flight": _dataclass_from(FlightSettings, data.get("flight"), "flight"),
        "navigation": _dataclass_from(NavigationSettings, data.get("navigation"), "navigation"),
    }
    if data.get("home_map") is not None:
        home = np.asarray(data["home_map"], np.float64).reshape(-1)
        if home.shape != (3,) or not np.isfinite(home).all():
            raise ValueError(f"home_map must be 3 finite coordinates, got {data['home_map']!r}")
        options["home_floor_map"] = home
    mission = Mission.in_church(int(data.get("world_seed", 0)), **options)
    tasks = data.get("tasks")
    if not isinstance(tasks, list) or not tasks:
        raise ValueError("a mission spec needs a non-empty list of 'tasks'")
    mission.takeoff()
    for k, task in enumerate(tasks):
        if not isinstance(task, dict) or "objects" not in task:
            raise ValueError(f"task {k}: a mapping with 'objects' is expected")
        reqs = {key: task[key] for key in task if key != "objects"}
        try:
            req = Requirement.from_dict(reqs)
        except (TypeError, ValueError) as error:
            raise ValueError(f"task {k}: {error}") from None
        objects = task["objects"]
        if objects == "all":
            objects = list(mission.catalogue)
        if not isinstance(objects, list) or not objects:
            raise ValueError(f"task {k}: 'objects' must be a non-empty list (or 'all')")
        mission.document(
            *[_object_from(o, mission.catalogue) for o in objects],
            technique=req.technique,
            gsd_mm_per_px=req.gsd_mm_per_px,
            max_incidence_deg=req.max_incidence_deg,
            overlap=req.overlap,
            standoff_m=req.standoff_m,
        )
    return mission.land()


__all__ = [
    "Mission",
    "PlanError",
    "load_spec",
    "mission_from_spec",
    "default_spec_path",
    "replace",
]
