# SPDX-License-Identifier: BSD-3-Clause
"""The multirotor dynamics from Python: hover holds, bad input is refused with a message, gusts
repeat per seed, a wall ends a batch run with a collision."""

from __future__ import annotations

import numpy as np
import pytest
from dronument.sim import (
    ContactMonitor,
    Multirotor,
    MultirotorSettings,
    Primitive,
    WindField,
    World,
)


def test_hover_holds_for_ten_seconds():
    vehicle = Multirotor()
    vehicle.set_state(p_world=(1.0, 2.0, 5.0))
    commands = np.tile(vehicle.hover_command(), (5000, 1))
    run = vehicle.run(commands, 0.002)
    assert run.p_world.shape == (5000, 3) and run.rotor_speed_rad_s.shape == (5000, 4)
    assert np.abs(run.p_world - [1.0, 2.0, 5.0]).max() < 1e-3
    assert run.t_s[-1] == pytest.approx(10.0)
    assert vehicle.outputs().specific_force_body_mps2[2] == pytest.approx(9.81)


def test_bad_input_raises_value_error_with_a_message():
    vehicle = Multirotor()
    with pytest.raises(ValueError, match="dt_s must be a positive"):
        vehicle.step(0.0, vehicle.hover_command())
    with pytest.raises(ValueError, match="non-finite"):
        vehicle.step(0.002, [np.nan, 700.0, 700.0, 700.0])
    with pytest.raises(ValueError, match="expected 4 rotor commands, got 3"):
        vehicle.step(0.002, [700.0, 700.0, 700.0])
    with pytest.raises(ValueError, match="one column per rotor"):
        vehicle.run(np.zeros((10, 6)), 0.002)
    with pytest.raises(ValueError, match="rotor_count must be 4, 6 or 8"):
        Multirotor(MultirotorSettings(rotor_count=5))
    with pytest.raises(ValueError, match="mass_kg"):
        Multirotor(MultirotorSettings(mass_kg=-1.0))


def test_same_seed_same_gust_bytes():
    def gusts(seed: int) -> bytes:
        field = WindField.church_stack_effect(gust_sigma_mps=2.0, seed=seed)
        return field.gusts(1000, 0.002).tobytes()

    assert gusts(3) == gusts(3)
    assert gusts(3) != gusts(4)
    stack = WindField.church_stack_effect()
    assert stack.steady_at([0.5, 0.0, 1.5])[0, 0] > 0.1  # in at the west door


def test_wall_ends_the_run_with_a_collision():
    world = World(
        [
            Primitive.box([-5.0, -5.0, -0.3], [10.0, 5.0, 0.0], "floor"),
            Primitive.box([2.0, -5.0, 0.0], [2.5, 5.0, 4.0], "wall"),
        ]
    )
    vehicle = Multirotor()
    vehicle.set_state(p_world=(1.0, 0.0, 1.5), v_world=(1.0, 0.0, 0.0))
    run = vehicle.run(
        np.tile(vehicle.hover_command(), (2000, 1)),
        0.002,
        floor_height_m=0.0,
        contact=ContactMonitor(world),
    )
    assert run.collision is not None and run.collision.label == "wall"
    assert len(run.t_s) < 2000
