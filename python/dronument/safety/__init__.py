# SPDX-License-Identifier: BSD-3-Clause
"""Safety: the fault-detection state machine (:class:`SafetySupervisor`, ranked reactions from
warn to disarm, the three flight modes, the operator's commands and link) and the battery
discharge model it watches (:class:`Battery`). The states and transitions are listed by
:func:`transitions` and drawn by :func:`transition_graph` (DOT) or
:func:`draw_transition_graph` (matplotlib)."""

from dronument.safety.battery import Battery, BatteryStatus
from dronument.safety.graph import (
    SafetyTransition,
    draw_transition_graph,
    transition_graph,
    transitions,
    write_transition_graph,
)
from dronument.safety.settings import BatterySettings, SafetySettings, StreamCheckSettings
from dronument.safety.status import (
    ClearCondition,
    CommandResult,
    FlightMode,
    MclHealth,
    OperatorCommand,
    SafetyAction,
    SafetyCheck,
    SafetyState,
)
from dronument.safety.supervisor import (
    SafetyCause,
    SafetyInputs,
    SafetyStatus,
    SafetySupervisor,
    StreamInput,
    clear_condition,
)

__all__ = [
    "Battery",
    "BatterySettings",
    "BatteryStatus",
    "ClearCondition",
    "CommandResult",
    "FlightMode",
    "MclHealth",
    "OperatorCommand",
    "SafetyAction",
    "SafetyCause",
    "SafetyCheck",
    "SafetyInputs",
    "SafetySettings",
    "SafetyState",
    "SafetyStatus",
    "SafetySupervisor",
    "SafetyTransition",
    "StreamCheckSettings",
    "StreamInput",
    "clear_condition",
    "draw_transition_graph",
    "transition_graph",
    "transitions",
    "write_transition_graph",
]
