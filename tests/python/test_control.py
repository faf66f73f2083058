# SPDX-License-Identifier: BSD-3-Clause
"""The controllers from Python: the SO(3) controller, rate loop and mixer hold the simulated
multirotor in hover and climb it to a new height; a NaN estimate gives the invalid status and a
finite command; the mixer reproduces thrust and torques and flags saturation."""

from __future__ import annotations

import numpy as np
import pytest
from dronument.control import (
    ControlStatus,
    Mixer,
    RateController,
    So3Controller,
    So3ControllerSettings,
    StateEstimate,
    TrackingReference,
)
from dronument.sim import Multirotor

DT_S = 0.002  # dynamics, rate loop and mixer at 500 Hz; the SO(3) controller at 100 Hz


def fly(vehicle: Multirotor, reference: TrackingReference, steps: int) -> list[ControlStatus]:
    so3, rate, mixer = So3Controller(), RateController(), Mixer()
    saturated, statuses = False, []
    for k in range(steps):
        if k % 5 == 0:
            command = so3.update(vehicle.state, reference)  # perfect state
            statuses.append(command.status)
        torque = rate.update(command.omega_body_rad_s, vehicle.state.omega_body, DT_S, saturated)
        rotors = mixer.mix(command.thrust_n, torque.torque_body_nm)
        saturated = rotors.saturated
        vehicle.step(DT_S, rotors.rotor_speed_cmd_rad_s)
    return statuses


def test_hover_holds_and_a_climb_settles():
    vehicle = Multirotor()
    vehicle.set_state(p_world=(1.0, 2.0, 3.0))
    statuses = fly(vehicle, TrackingReference(p_world=(1.0, 2.0, 3.0)), 1000)
    assert np.linalg.norm(vehicle.state.p_world - [1.0, 2.0, 3.0]) < 0.01
    assert set(statuses) == {ControlStatus.OK}
    fly(vehicle, TrackingReference(p_world=(1.0, 2.0, 4.0)), 1500)
    assert np.linalg.norm(vehicle.state.p_world - [1.0, 2.0, 4.0]) < 0.02


def test_nan_estimate_gives_the_invalid_status_and_a_finite_command():
    so3 = So3Controller()
    bad = StateEstimate(p_world=(np.nan, 0.0, 0.0))
    command = so3.update(bad, TrackingReference())
    assert command.status is ControlStatus.INVALID_INPUT and command.status.label == "invalid_input"
    assert np.isfinite(command.thrust_n) and np.isfinite(command.omega_body_rad_s).all()
    assert command.thrust_n == pytest.approx(so3.hover_thrust_n)
    torque = RateController().update((0.0, 0.0, 0.0), (np.nan, 0.0, 0.0), DT_S)
    assert torque.invalid_input and np.isfinite(torque.torque_body_nm).all()


def test_unreachable_tilt_is_reported_and_the_command_is_level():
    command = So3Controller().update(StateEstimate(), TrackingReference(a_world=(3.0, 0.0, -20.0)))
    assert command.status is ControlStatus.UNREACHABLE_TILT
    assert command.tilt_des_rad == 0.0 and np.isfinite(command.omega_body_rad_s).all()
    limited = So3Controller(So3ControllerSettings(max_tilt_rad=0.5)).update(
        StateEstimate(), TrackingReference(a_world=(50.0, 0.0, 0.0))
    )
    assert limited.tilt_limited and limited.tilt_des_rad == pytest.approx(0.5)


def test_mixer_round_trip_and_saturation():
    mixer = Mixer()
    out = mixer.mix(49.05, (0.5, -0.3, 0.1))
    assert not out.saturated
    np.testing.assert_allclose(out.achieved, [49.05, 0.5, -0.3, 0.1], atol=1e-9)
    np.testing.assert_allclose(mixer.allocation @ out.rotor_thrust_n, out.achieved, atol=1e-12)
    assert mixer.mix(49.05, (0.0, 0.0, 5.0)).yaw_limited
    with pytest.raises(ValueError, match="must be finite"):
        mixer.mix(np.nan, (0.0, 0.0, 0.0))
