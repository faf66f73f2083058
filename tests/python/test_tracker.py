# SPDX-License-Identifier: BSD-3-Clause
"""The MPC tracker through its Python face: a waypoint step flown within the limits, the QP
export, and bad input refused."""

from __future__ import annotations

import numpy as np
import pytest
from dronument.control import AxisLimits, MpcTracker, QpStatus, TrackerSettings


def fly(tracker: MpcTracker, goal, seconds: float):
    outputs = []
    for i in range(round(seconds / tracker.settings.control_period_s)):
        outputs.append(tracker.update(i * tracker.settings.control_period_s, goal))
    return outputs


def test_a_waypoint_step_is_tracked_within_the_limits():
    settings = TrackerSettings(ascending=AxisLimits(speed=2.0), descending=AxisLimits(speed=0.5))
    tracker = MpcTracker(settings)
    goal = np.array([3.0, -2.0, 8.0, 0.5])
    outputs = fly(tracker, goal, 15.0)
    reference = np.stack([o.reference for o in outputs])  # steps x axis x derivative
    assert np.allclose(outputs[-1].reference[:, 0], goal, atol=1e-3)
    assert np.allclose(outputs[-1].reference[:, 1], 0.0, atol=1e-3)
    # The boxes hold at the horizon samples; between samples the virtual state may pass them by
    # a little (the C++ tests measure <= 0.005 m/s and <= 0.045 m/s^2); asserted with margins.
    assert np.abs(reference[:, :2, 1]).max() <= 1.0 + 0.005
    assert reference[:, 2, 1].max() == pytest.approx(2.0, abs=0.01)
    assert np.abs(reference[:, 3, 1]).max() <= 1.0 + 0.005
    assert np.abs(reference[:, :, 2]).max() <= 1.0 + 0.05
    statuses = {s for o in outputs for s in o.status}
    assert statuses <= {QpStatus.SOLVED, QpStatus.SOFTENED}
    assert all(np.isfinite(o.solve_time_s).all() for o in outputs)
    assert outputs[-1].horizon.shape == (40, 16)
    assert outputs[-1].braking[0]


def test_the_exported_qp_holds_the_trackers_solution():
    tracker = MpcTracker()
    fly(tracker, [6.0, 0.0, 0.0, 0.0], 1.2)
    qp = tracker.axis_qp(0)
    assert qp.H.shape == (40, 40) and qp.A.shape == (160, 40) and not qp.softened
    row = qp.A @ qp.solution
    assert np.all(row <= qp.upper + 1e-8 * (1 + np.abs(qp.upper)))
    assert np.all(row >= qp.lower - 1e-8 * (1 + np.abs(qp.lower)))
    objective = 0.5 * qp.solution @ qp.H @ qp.solution + qp.f @ qp.solution
    assert objective == pytest.approx(qp.objective, rel=1e-9)


def test_bad_input_raises_value_error():
    tracker = MpcTracker()
    with pytest.raises(ValueError, match="no QP"):
        tracker.axis_qp(0)
    with pytest.raises(ValueError, match="40 x 4"):
        tracker.update(0.0, np.zeros((39, 4)))
    desired = np.zeros((40, 4))
    desired[5, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        tracker.update(0.0, desired)
    with pytest.raises(ValueError, match="4 x 4"):
        tracker.reset(np.zeros(3))
    with pytest.raises(ValueError, match="axis"):
        fly(tracker, [0.0, 0.0, 0.0, 0.0], 0.01)
        tracker.axis_qp(7)
    with pytest.raises(ValueError, match="horizontal.speed"):
        MpcTracker(TrackerSettings(horizontal=AxisLimits(speed=-1.0)))
    with pytest.raises(ValueError, match="unknown setting"):
        TrackerSettings.from_dict({"horizon": 3})
