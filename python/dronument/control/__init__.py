# SPDX-License-Identifier: BSD-3-Clause
"""Control: the MPC tracker (:class:`MpcTracker`, a virtual vehicle per axis driven by a horizon
QP towards the desired trajectory, whose smooth state the controller tracks), the SO(3)
acceleration-tracking controller, the autopilot's body-rate loop and the mixer to rotor speeds,
and the closed loop (:class:`ClosedLoop`: dynamics, sensors, the localization, the MPC and the
controllers, lockstep)."""

from dronument.control.attitude import (
    AttitudeCommand,
    ControlStatus,
    Mixer,
    MixerOutput,
    RateCommand,
    RateController,
    RateControllerSettings,
    So3Controller,
    So3ControllerSettings,
    StateEstimate,
    TrackingReference,
)
from dronument.control.loop import (
    ClosedLoop,
    ClosedLoopResult,
    FaultKind,
    FlightEnd,
    FlightPhase,
    ReferenceStage,
    SensorStream,
    tracker_for,
)
from dronument.control.tracker import (
    AxisLimits,
    AxisQp,
    MpcTracker,
    QpStatus,
    TrackerOutput,
    TrackerSettings,
)

__all__ = [
    "AttitudeCommand",
    "AxisLimits",
    "AxisQp",
    "ClosedLoop",
    "ClosedLoopResult",
    "ControlStatus",
    "FaultKind",
    "FlightEnd",
    "FlightPhase",
    "Mixer",
    "MixerOutput",
    "MpcTracker",
    "QpStatus",
    "RateCommand",
    "ReferenceStage",
    "RateController",
    "RateControllerSettings",
    "SensorStream",
    "So3Controller",
    "So3ControllerSettings",
    "StateEstimate",
    "TrackerOutput",
    "TrackerSettings",
    "TrackingReference",
    "tracker_for",
]
