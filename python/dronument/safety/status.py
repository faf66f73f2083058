# SPDX-License-Identifier: BSD-3-Clause
"""The safety supervisor's enums, mirroring the C++ ones value for value (a test checks it);
``.label`` is the C++ binding's lower-case name."""

from __future__ import annotations

from dronument.core.enums import LabelledEnum


class SafetyAction(LabelledEnum):
    """Reactions ranked by severity (PX4's ordering): the most severe active cause wins."""

    NONE = 0
    WARN = 1
    HOLD = 2  # hover in place, the mission paused
    TERMINATE_TRAJECTORY = 3  # drop the trajectory, hover where the vehicle stops
    RETURN_TO_TAKEOFF = 4  # fly back to the takeoff point and land there
    LAND = 5  # controlled landing in place with position feedback
    FAILSAFE_LAND = 6  # attitude-only descent without position feedback
    DISARM = 7  # motors off; final


class FlightMode(LabelledEnum):
    """Who steers: the operator's set-points, the operator filtered against obstacles, or a
    mission."""

    MANUAL = 0
    SEMI_AUTONOMOUS = 1
    AUTONOMOUS = 2


class SafetyState(LabelledEnum):
    NOMINAL = 0
    WARNING = 1
    HOLD = 2
    TRAJECTORY_TERMINATED = 3
    RETURNING = 4
    LANDING = 5
    FAILSAFE_LANDING = 6
    OPERATOR_CONTROL = 7
    DISARMED = 8


class SafetyCheck(LabelledEnum):
    """The rule behind a cause."""

    SENSOR_TIMEOUT = 0
    SENSOR_FROZEN = 1
    SENSOR_RATE = 2
    ESTIMATE_MISSING = 3
    MCL_AMBIGUOUS = 4
    MCL_LOST = 5
    ICP_REJECTED = 6
    INNOVATION = 7
    COVARIANCE = 8
    DISAGREEMENT = 9
    POSITION_ERROR = 10
    TILT = 11
    TILT_ERROR = 12
    HEADING_ERROR = 13
    THROTTLE = 14
    BATTERY_LOW = 15
    BATTERY_CRITICAL = 16
    BATTERY_SAG = 17
    BATTERY_RETURN_TIME = 18
    BATTERY_LAND_TIME = 19
    SAFETY_AREA = 20
    HEIGHT_LIMIT = 21
    OBSTACLE = 22
    OPERATOR_LINK = 23
    OPERATOR_COMMAND = 24
    TOUCHDOWN = 25
    SENSOR_BLANK = 26  # a message without valid values (depth-camera blackout)
    ESTIMATE_DIVERGED = 27  # the localizer flags its fused state diverged


class MclHealth(LabelledEnum):
    """The global localization as the supervisor sees it (converged, searching, lost)."""

    OK = 0
    AMBIGUOUS = 1
    LOST = 2


class OperatorCommand(LabelledEnum):
    """What the operator can send, at most one per step (see :class:`SafetySupervisor` for the
    priority policy)."""

    NONE = 0
    TAKEOVER = 1
    SEMI_AUTONOMOUS = 2
    AUTONOMOUS = 3
    HOLD = 4
    TERMINATE_TRAJECTORY = 5
    RETURN_TO_TAKEOFF = 6
    LAND = 7
    FAILSAFE_LAND = 8
    DISARM = 9
    ESCALATE = 10


class CommandResult(LabelledEnum):
    NONE = 0
    ACCEPTED = 1
    REFUSED = 2


class ClearCondition(LabelledEnum):
    """How an enforced action ends."""

    CAUSE_CLEARS = 0
    OPERATOR = 1
    NEVER = 2
