# SPDX-License-Identifier: BSD-3-Clause
"""Sensors polled step by step: the same streams as simulate_flight; bad input refused."""

from __future__ import annotations

import dronument
import numpy as np
import pytest
from conftest import box_room_primitives
from dronument.sim import (
    LiveSensors,
    Multirotor,
    SensorConfig,
    StateHistory,
    WorldEffects,
    plan,
    simulate_flight,
)


@pytest.fixture(scope="module")
def room():
    return dronument.World(box_room_primitives("wall"), "room")


EFFECTS = WorldEffects(
    walkers=((3.0, 2.0, 0.0, 7.0, 4.0, 0.0, 1.0, 0.25, 1.75),), dust_probability=0.02
)


def _concat(parts, key):
    return np.concatenate([getattr(p, key) for p in parts])


def test_polled_streams_equal_simulate_flight(room):
    trajectory = plan([[2.0, 3.0, 1.0], [4.0, 2.5, 1.5]], hover_s=0.2)
    t0, t1 = float(trajectory.t_s[0]), float(trajectory.t_s[-1])
    flight = simulate_flight(room, trajectory, effects=EFFECTS, seed=5)
    live = LiveSensors(room, SensorConfig(), EFFECTS, seed=5, t0_s=t0, t1_s=t1)
    times = np.append(np.arange(t0, t1, 0.002), t1)
    parts = [live.poll(trajectory, t) for t in times]
    for key in (
        "scan_stamp_s",
        "scan_range_m",
        "range_down_stamp_s",
        "range_down_m",
        "range_up_stamp_s",
        "range_up_m",
        "depth_stamp_s",
        "depth_m",
    ):
        polled, batch = _concat(parts, key), getattr(flight, key)
        assert polled.dtype == batch.dtype and polled.tobytes() == batch.tobytes(), key
    assert len(flight.scan_stamp_s) > 10 and len(flight.depth_stamp_s) > 3
    for i, imu in enumerate(flight.imu):
        for key, batch in imu.items():
            if key == "R_body_imu":
                assert np.array_equal(parts[0].imu[i][key], batch)
                continue
            polled = np.concatenate([p.imu[i][key] for p in parts])
            assert polled.tobytes() == np.asarray(batch).tobytes(), (i, key)


def test_a_hovering_vehicle_feeds_the_sensors(room):
    vehicle = Multirotor()
    vehicle.set_state(p_world=(5.0, 3.0, 1.5))
    live = LiveSensors(room, SensorConfig(imu_count=1), seed=1)
    live.poll(vehicle)
    scans = 0
    for _ in range(250):  # 0.5 s at 500 Hz
        vehicle.step(0.002, vehicle.hover_command())
        messages = live.poll(vehicle)
        scans += len(messages.scan_stamp_s)
    assert 9 <= scans <= 10  # revolutions ended by 0.5 s
    assert messages.imu[0]["accel_mps2"][-1, 2] == pytest.approx(9.81, abs=0.3)


def test_bad_input_raises_value_error(room):
    history = StateHistory(horizon_s=1.0)
    still = dict(
        p_world=(5.0, 3.0, 1.5),
        v_world=(0.0, 0.0, 0.0),
        a_world=(0.0, 0.0, 0.0),
        q_world_body=(1.0, 0.0, 0.0, 0.0),
        omega_body=(0.0, 0.0, 0.0),
        specific_force_body=(0.0, 0.0, 9.81),
    )
    history.append(0.0, **still)
    history.append(0.1, **still)
    with pytest.raises(ValueError, match="backwards"):
        history.append(0.05, **still)
    with pytest.raises(ValueError, match="non-finite"):
        history.append(0.2, **{**still, "p_world": (np.nan, 0.0, 0.0)})
    with pytest.raises(ValueError, match="one row per time stamp"):
        history.append_many(
            [0.3, 0.4], *(np.zeros((1, 4 if k == "q_world_body" else 3)) for k in still)
        )
    live = LiveSensors(room)
    live.poll(history, 0.1)
    with pytest.raises(ValueError, match="backwards"):
        live.poll(history, 0.05)
    with pytest.raises(ValueError, match="after the last state"):
        live.poll(history, 0.5)
    with pytest.raises(ValueError):
        live.poll(history)  # no time
