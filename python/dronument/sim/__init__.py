# SPDX-License-Identifier: BSD-3-Clause
"""Simulation: analytic worlds and the procedural church (:func:`church`), simulated laser
surveys, flight trajectories (the paper's trials, waypoints, replayed TUM flights), every
sensor stream of a flight (:func:`simulate_flight`, or polled step by step with
:class:`LiveSensors`) and the multirotor's dynamics with wind and
contact (:class:`Multirotor`)."""

from dronument.sim.dynamics import (
    ContactMonitor,
    Multirotor,
    MultirotorRun,
    MultirotorSettings,
    MultirotorState,
    WindField,
)
from dronument.sim.flight import (
    DepthCameraSettings,
    ImuSettings,
    LidarSettings,
    RangefinderSettings,
    SensorConfig,
    WorldEffects,
    simulate_flight,
)
from dronument.sim.live import LiveSensors, SensorMessages, StateHistory
from dronument.sim.survey import TlsScanner, church_stations, free_space_stations, simulate_survey
from dronument.sim.trajectory import (
    PAPER_TRIALS,
    FlightTrajectory,
    collisions,
    paper_trial,
    plan,
    replay_tum,
)
from dronument.sim.world import ChurchParams, Primitive, World, church

__all__ = [
    "PAPER_TRIALS",
    "ChurchParams",
    "ContactMonitor",
    "Primitive",
    "DepthCameraSettings",
    "FlightTrajectory",
    "ImuSettings",
    "LidarSettings",
    "LiveSensors",
    "Multirotor",
    "MultirotorRun",
    "MultirotorSettings",
    "MultirotorState",
    "RangefinderSettings",
    "SensorConfig",
    "SensorMessages",
    "StateHistory",
    "TlsScanner",
    "WindField",
    "World",
    "WorldEffects",
    "church",
    "church_stations",
    "collisions",
    "free_space_stations",
    "paper_trial",
    "plan",
    "replay_tum",
    "simulate_flight",
    "simulate_survey",
]
