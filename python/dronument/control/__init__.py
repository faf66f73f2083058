# SPDX-License-Identifier: BSD-3-Clause
"""Control: the SO(3) acceleration-tracking controller, the autopilot's body-rate loop and the
mixer to rotor speeds."""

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

__all__ = [
    "AttitudeCommand",
    "ControlStatus",
    "Mixer",
    "MixerOutput",
    "RateCommand",
    "RateController",
    "RateControllerSettings",
    "So3Controller",
    "So3ControllerSettings",
    "StateEstimate",
    "TrackingReference",
]
