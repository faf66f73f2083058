# SPDX-License-Identifier: BSD-3-Clause
"""The fault-detection state machine, in C++: observations in, one ranked reaction out, stepped
at 100 Hz by the loop with the time passed in (no clock is read; the same inputs give the same
outputs).

Rules (the C++ header ``safety_supervisor.hpp`` states them in full):

- Every check maps an observation to a demanded :class:`SafetyAction`; the most severe wins.
  Warn clears with its cause; hold and above latch and never fall by themselves.
- The first reaction comes in the step its threshold is crossed; a further automatic rise waits
  ``escalation_spacing_s`` (2 s) after the previous one, except disarm.
- The control checks are muted for ``mute_after_switch_s`` after ``controller_switched``.
- Operator priority: disarmed is final; disarm is always accepted; takeover is accepted in every
  other state (in manual mode the checks only warn, except link loss and the tilt-error disarm);
  ordered reactions act at once, and a lower one only when no active cause demands more; resuming
  an automatic mode needs no active cause demanding a reaction. A command counts as a heartbeat.
- Operator link silent for ``link_loss_s``: hold; ``link_loss_hold_s`` later: return (or land
  where the battery cannot make the return).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from dronument import _core
from dronument.core.settings import to_native
from dronument.safety.battery import BatteryStatus
from dronument.safety.settings import STREAMS, SafetySettings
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


@dataclass(frozen=True)
class StreamInput:
    """One sensor stream: time of its newest message, whether its values repeat exactly or are
    all invalid, its measured rate. An absent stream is not checked."""

    present: bool = True
    last_message_s: float = 0.0
    frozen: bool = False
    blank: bool = False  # its newest message carries no valid value (a blackout)
    rate_hz: float = math.inf


@dataclass(frozen=True)
class SafetyInputs:
    """Mirror of the C++ ``SafetyInputs``: what the loop observes at one step. A NaN in a
    watched value fails its check."""

    lidar: StreamInput = StreamInput()
    imu: StreamInput = StreamInput()
    range_down: StreamInput = StreamInput()
    range_up: StreamInput = StreamInput()
    depth: StreamInput = StreamInput()
    # Estimation.
    estimate_time_s: float = 0.0
    estimate_valid: bool = True
    mcl: MclHealth = MclHealth.OK
    estimate_diverged: bool = False  # the localizer flags its fused state diverged
    icp_rejected_run: int = 0
    innovation_m: float = 0.0
    innovation_heading_rad: float = 0.0
    position_cov_trace_m2: float = 0.0
    mcl_fused_disagreement_m: float = 0.0
    # Control.
    airborne: bool = True
    controller_switched: bool = False
    touchdown: bool = False
    position_error_m: float = 0.0
    tilt_rad: float = 0.0
    tilt_error_rad: float = 0.0
    heading_error_rad: float = 0.0
    throttle: float = 0.0
    # Battery and the way home.
    battery_present: bool = True
    battery: BatteryStatus = BatteryStatus()
    height_above_ground_m: float = 0.0
    distance_to_takeoff_m: float = 0.0
    # Safety area and obstacles.
    inside_safety_area: bool = True
    z_world_m: float = 0.0
    obstacle_distance_m: float = math.inf
    stopping_distance_m: float = 0.0
    # The operator.
    command: OperatorCommand = OperatorCommand.NONE
    operator_heartbeat_s: float = 0.0

    def stamped(self, t_s: float, *streams: str) -> "SafetyInputs":
        """A copy with the estimate, the operator heartbeat and the named streams (all five by
        default) stamped at `t_s`: a healthy step of a synthetic flight."""
        names = streams or STREAMS
        unknown = sorted(set(names) - set(STREAMS))
        if unknown:
            raise ValueError(f"unknown stream(s) {unknown}; known: {list(STREAMS)}")
        fresh = {s: replace(getattr(self, s), last_message_s=t_s) for s in names}
        return replace(self, estimate_time_s=t_s, operator_heartbeat_s=t_s, **fresh)

    def native(self) -> _core.SafetyInputs:
        labelled = replace(
            self,
            mcl=MclHealth(self.mcl).label,  # type: ignore[arg-type]
            command=OperatorCommand(self.command).label,  # type: ignore[arg-type]
        )
        return to_native(labelled, _core.SafetyInputs())


@dataclass(frozen=True)
class SafetyCause:
    check: SafetyCheck
    action: SafetyAction  # what the rule demands, after the mode's cap
    message: str


@dataclass(frozen=True)
class SafetyStatus:
    """The supervisor's verdict for one step."""

    t_s: float
    action: SafetyAction  # what the loop must do now
    mode: FlightMode  # the mode the operator selected
    state: SafetyState
    causes: tuple[SafetyCause, ...]  # active causes, most severe first
    demanded: SafetyAction  # above `action` while an escalation waits for its spacing
    escalation_pending: bool
    muted: bool  # control checks muted after a controller or tracker switch
    command_result: CommandResult
    command_message: str
    time_to_land_s: float
    time_to_return_s: float

    @classmethod
    def from_native(cls, s: _core.SafetyStatus) -> "SafetyStatus":
        causes = tuple(
            SafetyCause(SafetyCheck(int(c.check)), SafetyAction(int(c.action)), c.message)
            for c in s.causes
        )
        return cls(
            float(s.t_s),
            SafetyAction(int(s.action)),
            FlightMode(int(s.mode)),
            SafetyState(int(s.state)),
            causes,
            SafetyAction(int(s.demanded)),
            bool(s.escalation_pending),
            bool(s.muted),
            CommandResult(int(s.command_result)),
            str(s.command_message),
            float(s.time_to_land_s),
            float(s.time_to_return_s),
        )

    def has(self, check: SafetyCheck) -> bool:
        """Whether a cause of this check is active."""
        return any(c.check == check for c in self.causes)


class SafetySupervisor:
    """The supervisor; see the module's docstring for its rules and operator policy."""

    def __init__(self, settings: SafetySettings = SafetySettings()):
        self.settings = settings
        self._supervisor = _core.SafetySupervisor(settings.native())

    def step(self, t_s: float, inputs: SafetyInputs) -> SafetyStatus:
        """One step at `t_s` (s, finite, not before the previous step)."""
        return SafetyStatus.from_native(self._supervisor.step(float(t_s), inputs.native()))

    @property
    def status(self) -> SafetyStatus:
        return SafetyStatus.from_native(self._supervisor.status)

    @property
    def state(self) -> SafetyState:
        return SafetyState(int(self._supervisor.state))


def clear_condition(action: SafetyAction) -> ClearCondition:
    """How an enforced action ends: warn with its cause, hold to failsafe landing by the
    operator, disarm never."""
    return ClearCondition(int(_core.clear_condition(_core.SafetyAction(int(action)))))
