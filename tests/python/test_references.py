# SPDX-License-Identifier: BSD-3-Clause
"""References for the tracker: hover, takeoff, landing, loops and joins, and the check that
refuses a reference through a wall, into unknown space or beyond the limits before flight."""

from __future__ import annotations

import numpy as np
import pytest
from dronument.control.references import (
    ReferenceLimits,
    check_reference,
    concatenate,
    hover,
    landing,
    loop,
    takeoff,
)
from dronument.sim import plan


def test_takeoff_hover_landing_join_into_one_smooth_reference():
    up = takeoff([10.0, 0.0, 0.15], 2.0, yaw_rad=0.3)
    stay = hover(up.p_world[-1], 3.0, yaw_rad=0.3)
    down = landing(stay.p_world[-1], floor_z_m=0.0, yaw_rad=0.3)
    mission = concatenate(up, stay, down)
    assert np.all(np.diff(mission.t_s) > 0)
    assert np.allclose(mission.p_world[0], [10.0, 0.0, 0.15])
    assert mission.p_world[:, 2].max() == pytest.approx(2.15)
    assert mission.p_world[-1, 2] == pytest.approx(-0.3)  # keeps pressing down until touchdown
    assert np.abs(mission.v_world[:, 2]).max() <= 0.5 + 1e-9
    assert mission.duration_s == pytest.approx(
        up.duration_s + stay.duration_s + down.duration_s, abs=0.05
    )


def test_loops_repeat_a_closed_path_and_refuse_an_open_one():
    square = plan([[8, -1, 2], [12, -1, 2], [12, 1, 2], [8, 1, 2], [8, -1, 2]], 0.8, hover_s=0.5)
    three = loop(square, 3)
    assert three.duration_s == pytest.approx(3 * square.duration_s, rel=0.01)
    assert three.length_m == pytest.approx(3 * square.length_m, rel=1e-6)
    with pytest.raises(ValueError, match="does not close"):
        loop(plan([[8, -1, 2], [12, -1, 2]], 0.8), 2)
    with pytest.raises(ValueError, match="starts .* from where part 0 ends"):
        concatenate(hover([0, 0, 1], 1.0), hover([5, 0, 1], 1.0))


def test_references_through_walls_unknown_space_or_beyond_limits_are_refused(church_lmap):
    shift = church_lmap.origin_shift_m
    octree = church_lmap.octree
    nave = plan(np.array([[8.0, 0.0, 2.5], [20.0, 0.0, 2.5]]) - shift, 0.8)
    check_reference(nave, octree)  # down the nave: free and known
    mission = concatenate(
        takeoff(np.array([10.0, 0.0, 0.15]) - shift, 2.0),
        hover(np.array([10.0, 0.0, 2.15]) - shift, 1.0),
    )
    check_reference(mission, octree)  # from the floor: judged above it
    through_wall = plan(np.array([[15.0, 0.0, 2.0], [15.0, -12.0, 2.0]]) - shift, 0.8)
    with pytest.raises(ValueError, match="occupied space"):
        check_reference(through_wall, octree)
    outside = hover(np.array([15.0, 0.0, 40.0]) - shift, 1.0)
    with pytest.raises(ValueError, match="unknown space|occupied space"):
        check_reference(outside, octree)
    fast = plan(np.array([[8.0, 0.0, 2.5], [20.0, 0.0, 2.5]]) - shift, 3.0, max_accel_mps2=2.0)
    with pytest.raises(ValueError, match="horizontal speed over 2.5"):
        check_reference(fast, octree)
    with pytest.raises(ValueError, match="height outside"):
        check_reference(nave, octree, ReferenceLimits(max_height_m=2.0 - shift[2]))


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="p_world"):
        hover([0, 0], 1.0)
    with pytest.raises(ValueError, match="positive duration"):
        hover([0, 0, 1], 0.0)
    with pytest.raises(ValueError, match="takeoff height"):
        takeoff([0, 0, 0], -1.0)
    with pytest.raises(ValueError, match="above the floor"):
        landing([0, 0, 0.0], floor_z_m=0.5)
    with pytest.raises(ValueError, match="laps"):
        loop(hover([0, 0, 1], 1.0), 0)
