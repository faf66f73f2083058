# SPDX-License-Identifier: BSD-3-Clause
"""Control: the MPC tracker (:class:`MpcTracker`), a virtual vehicle per axis driven by a
horizon QP towards the desired trajectory, whose smooth state the controller tracks."""

from dronument.control.tracker import (
    AxisLimits,
    AxisQp,
    MpcTracker,
    QpStatus,
    TrackerOutput,
    TrackerSettings,
)

__all__ = ["AxisLimits", "AxisQp", "MpcTracker", "QpStatus", "TrackerOutput", "TrackerSettings"]
