# SPDX-License-Identifier: BSD-3-Clause
"""Documentation missions: objects of interest, the camera and its techniques, viewpoints,
the tour and its trajectory in the map's known free space, visibility-constrained flight in the
closed loop, and the restorer's record. Start with :class:`Mission`."""

from dronument.mission.api import Mission, default_spec_path, load_spec, mission_from_spec
from dronument.mission.camera import CameraModel, Light, Requirement, Technique
from dronument.mission.navigator import MissionFlight, MissionRun, NavigationSettings, Shot
from dronument.mission.objects import (
    ObjectOfInterest,
    church_objects,
    cylindrical,
    pick_planar,
    planar,
)
from dronument.mission.planner import FlightSettings, MissionPlan, Task, plan_mission
from dronument.mission.record import evaluate, render_view, write_record
from dronument.mission.viewpoints import PlanError, Viewpoint

__all__ = [
    "CameraModel",
    "FlightSettings",
    "Light",
    "Mission",
    "MissionFlight",
    "MissionPlan",
    "MissionRun",
    "NavigationSettings",
    "ObjectOfInterest",
    "PlanError",
    "Requirement",
    "Shot",
    "Task",
    "Technique",
    "Viewpoint",
    "church_objects",
    "cylindrical",
    "default_spec_path",
    "evaluate",
    "load_spec",
    "mission_from_spec",
    "plan_mission",
    "pick_planar",
    "planar",
    "render_view",
    "write_record",
]
