# SPDX-License-Identifier: BSD-3-Clause
"""Settings of the safety supervisor and the battery model, mirroring the C++ ``SafetyParams``
and ``BatteryParams`` field by field (a test checks that the defaults agree). Defaults are the
ctu-mrs control manager's safety thresholds where it has one; actions are given by their labels
("warn", "hold", "terminate_trajectory", "return_to_takeoff", "land", "failsafe_land",
"disarm")."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from dronument import _core
from dronument.core.settings import build_settings, to_native

STREAMS = ("lidar", "imu", "range_down", "range_up", "depth")


@dataclass(frozen=True)
class StreamCheckSettings:
    """One sensor stream: lost after `timeout_s` without a message (or with frozen or blank
    values), reacting with `loss_action`; a measured rate below `min_rate_hz` (0: not checked)
    reacts with `rate_action`."""

    timeout_s: float = 0.5
    min_rate_hz: float = 0.0
    loss_action: str = "land"
    rate_action: str = "warn"


@dataclass(frozen=True)
class SafetySettings:
    """Mirror of the C++ ``SafetyParams``: thresholds (units in the names), the reactions of the
    configurable checks, the escalation spacing and the operator link."""

    lidar: StreamCheckSettings = StreamCheckSettings(0.3, 5.0, "land", "warn")
    imu: StreamCheckSettings = StreamCheckSettings(0.05, 100.0, "land", "warn")
    range_down: StreamCheckSettings = StreamCheckSettings(0.2, 25.0, "warn", "warn")
    range_up: StreamCheckSettings = StreamCheckSettings(0.2, 25.0, "warn", "warn")
    depth: StreamCheckSettings = StreamCheckSettings(0.2, 15.0, "hold", "warn")
    # Estimation.
    estimate_timeout_s: float = 0.1
    mcl_lost_s: float = 1.0
    mcl_lost_action: str = "land"
    diverged_s: float = 2.0  # a fused state diverged this long: `diverged_action`
    diverged_action: str = "failsafe_land"
    icp_rejected_warn: int = 5
    icp_rejected_land: int = 20
    innovation_land_m: float = 1.5
    innovation_heading_land_rad: float = math.radians(90.0)
    covariance_warn_m2: float = 0.25
    covariance_land_m2: float = 1.0
    disagreement_warn_m: float = 0.5
    disagreement_land_m: float = 1.0
    disagreement_action: str = "failsafe_land"  # beyond it the position is not to be trusted
    # Control (muted after a controller or tracker switch).
    position_error_warn_m: float = 0.75
    position_error_land_m: float = 1.5
    position_error_failsafe_m: float = 2.5
    tilt_land_rad: float = math.radians(75.0)
    tilt_error_disarm_rad: float = math.radians(20.0)
    tilt_error_disarm_s: float = 0.5
    heading_error_warn_rad: float = math.radians(45.0)
    heading_error_land_rad: float = math.radians(90.0)
    throttle_land: float = 0.8
    throttle_land_s: float = 1.0
    mute_after_switch_s: float = 1.0
    # Battery and the way home.
    battery_low_soc: float = 0.30
    battery_critical_soc: float = 0.15
    battery_sag_v: float = 1.0
    battery_sag_action: str = "land"
    land_speed_mps: float = 0.5
    return_speed_mps: float = 1.0
    battery_reserve_s: float = 30.0
    # Safety area and obstacles.
    min_height_m: float = -math.inf
    max_height_m: float = math.inf
    geofence_action: str = "land"
    obstacle_margin_m: float = 0.3
    obstacle_action: str = "hold"
    # The operator and the escalation.
    operator_link_required: bool = True
    link_loss_s: float = 1.0
    link_loss_hold_s: float = 5.0
    link_loss_action: str = "return_to_takeoff"
    escalation_spacing_s: float = 2.0
    initial_mode: str = "autonomous"

    def native(self) -> _core.SafetyParams:
        return to_native(self, _core.SafetyParams())

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "SafetySettings":
        """A stream's section overrides only the keys it names; the rest keep that stream's own
        defaults (not the generic :class:`StreamCheckSettings` ones)."""
        if not isinstance(settings, dict):
            raise ValueError("section 'safety' must be a mapping of settings")
        merged = dict(settings)
        defaults = cls()
        for stream in STREAMS:
            if isinstance(merged.get(stream), dict):
                merged[stream] = {**asdict(getattr(defaults, stream)), **merged[stream]}
        return build_settings(cls, merged, "safety")


@dataclass(frozen=True)
class BatterySettings:
    """Mirror of the C++ ``BatteryParams``: a 6-cell lithium-polymer pack of 266 Wh behind
    15 mOhm, with a per-cell open-circuit voltage curve (piecewise linear in the state of
    charge)."""

    capacity_wh: float = 266.4
    cells: int = 6
    internal_resistance_ohm: float = 0.015
    ocv_soc: tuple[float, ...] = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    ocv_cell_v: tuple[float, ...] = (
        3.27,
        3.50,
        3.61,
        3.69,
        3.73,
        3.77,
        3.80,
        3.84,
        3.90,
        3.97,
        4.06,
        4.20,
    )
    initial_soc: float = 1.0

    def native(self) -> _core.BatteryParams:
        return to_native(self, _core.BatteryParams())

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "BatterySettings":
        return build_settings(cls, settings, "battery")
