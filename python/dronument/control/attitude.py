# SPDX-License-Identifier: BSD-3-Clause
"""The SO(3) controller (Lee, Leok and McClamroch 2010, acceleration tracking), the autopilot's
body-rate loop and the mixer, in C++.

Estimate and reference in, body rates and collective thrust out (:class:`So3Controller`); body
rates to torques (:class:`RateController`); thrust and torques to rotor speeds for
:meth:`dronument.sim.Multirotor.step` (:class:`Mixer`). Frames: world z up, body z along the
thrust; attitudes are quaternions q_world_body as (w, x, y, z). A NaN or infinite estimate never
becomes a NaN command: the status says what happened and the command is a finite safe one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike

from dronument import _core
from dronument.core.arrays import FloatArray, positive
from dronument.core.enums import LabelledEnum
from dronument.core.settings import build_settings, to_native
from dronument.sim.dynamics import MultirotorSettings


class ControlStatus(LabelledEnum):
    """Mirrors the C++ ``ControlStatus``: anything but OK comes with a safe command (hover
    thrust, level at the estimated heading) for the safety supervisor to act on."""

    OK = 0
    UNREACHABLE_TILT = 1  # the desired force points at or below the horizon
    INVALID_INPUT = 2  # a NaN or infinite value in the estimate or the reference


@dataclass(frozen=True)
class So3ControllerSettings:
    """Mirror of the C++ ``So3ControllerParams``. Gains are mass-normalized (m/s^2 of desired
    acceleration per metre, per m/s); the defaults are the ctu-mrs SE(3) controller's "soft"
    set. The desired tilt is limited to 40 deg by scaling the horizontal acceleration, and the
    thrust to 0.9 of the rotors' maximum."""

    kp_per_s2: tuple[float, float, float] = (6.0, 6.0, 15.0)
    kv_per_s: tuple[float, float, float] = (4.0, 4.0, 8.0)
    kq_per_s: float = 5.0
    max_tilt_rad: float = math.radians(40.0)
    throttle_limit: float = 0.9
    acceleration_feedforward: bool = True
    jerk_feedforward: bool = True
    drag_feedforward: bool = True

    def native(self) -> _core.So3ControllerParams:
        return to_native(self, _core.So3ControllerParams())

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "So3ControllerSettings":
        return build_settings(cls, settings, "so3_controller")


@dataclass(frozen=True)
class RateControllerSettings:
    """Mirror of the C++ ``RateControllerParams``: per body axis, gains on the rate error as
    angular accelerations (P in 1/s, I in 1/s^2 clamped to a limit in rad/s^2, D on the
    measurement)."""

    kp_per_s: tuple[float, float, float] = (16.0, 16.0, 8.0)
    ki_per_s2: tuple[float, float, float] = (4.0, 4.0, 2.0)
    integral_limit_rad_s2: tuple[float, float, float] = (2.0, 2.0, 1.0)
    kd: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def native(self) -> _core.RateControllerParams:
        return to_native(self, _core.RateControllerParams())

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "RateControllerSettings":
        return build_settings(cls, settings, "rate_controller")


@dataclass(frozen=True)
class StateEstimate:
    """The vehicle's state from an estimator (never ground truth, by contract)."""

    p_world: ArrayLike = (0.0, 0.0, 0.0)
    v_world: ArrayLike = (0.0, 0.0, 0.0)
    q_world_body: ArrayLike = (1.0, 0.0, 0.0, 0.0)
    omega_body: ArrayLike = (0.0, 0.0, 0.0)


class EstimateLike(Protocol):
    """Anything with the estimate's four fields (a :class:`StateEstimate`, a simulator state)."""

    p_world: ArrayLike
    v_world: ArrayLike
    q_world_body: ArrayLike
    omega_body: ArrayLike


@dataclass(frozen=True)
class TrackingReference:
    """A smooth reference: position to jerk (world frame), heading (rad) and its rate."""

    p_world: ArrayLike = (0.0, 0.0, 0.0)
    v_world: ArrayLike = (0.0, 0.0, 0.0)
    a_world: ArrayLike = (0.0, 0.0, 0.0)
    j_world: ArrayLike = (0.0, 0.0, 0.0)
    heading_rad: float = 0.0
    heading_rate_rad_s: float = 0.0


@dataclass(frozen=True)
class AttitudeCommand:
    """What the SO(3) controller asks of the autopilot, with its status and saturation flags."""

    thrust_n: float
    omega_body_rad_s: FloatArray
    q_world_body_des: FloatArray
    a_thrust_world_mps2: FloatArray
    tilt_des_rad: float
    status: ControlStatus
    tilt_limited: bool
    thrust_limited: bool


@dataclass(frozen=True)
class RateCommand:
    torque_body_nm: FloatArray
    invalid_input: bool  # the gyro or the command was not finite: zero torque


@dataclass(frozen=True)
class MixerOutput:
    """Rotor speeds for the dynamics and what they deliver: (thrust N, torques N m)."""

    rotor_speed_cmd_rad_s: FloatArray
    rotor_thrust_n: FloatArray
    achieved: FloatArray
    roll_pitch_limited: bool
    thrust_limited: bool
    yaw_limited: bool

    @property
    def saturated(self) -> bool:
        return self.roll_pitch_limited or self.thrust_limited or self.yaw_limited


def _vector(values: ArrayLike, size: int) -> FloatArray:
    # NaN and inf pass on purpose: the controller reports them as a status.
    out = np.asarray(values, dtype=float).reshape(-1)
    if out.size != size:
        raise ValueError(f"expected {size} values, got {out.size}")
    return out


class So3Controller:
    """Geometric tracking on SO(3): estimate and reference to collective thrust and body rates,
    with the reference's acceleration and jerk fed forward."""

    def __init__(
        self,
        settings: So3ControllerSettings = So3ControllerSettings(),
        vehicle: MultirotorSettings = MultirotorSettings(),
    ):
        self.settings = settings
        self._controller = _core.So3Controller(settings.native(), vehicle.native())

    @property
    def hover_thrust_n(self) -> float:
        return float(self._controller.hover_thrust_n)

    @property
    def max_thrust_n(self) -> float:
        return float(self._controller.max_thrust_n)

    def update(self, estimate: EstimateLike, reference: TrackingReference) -> AttitudeCommand:
        s = _core.StateEstimate()
        s.p_world = _vector(estimate.p_world, 3)
        s.v_world = _vector(estimate.v_world, 3)
        s.q_world_body = _vector(estimate.q_world_body, 4)
        s.omega_body = _vector(estimate.omega_body, 3)
        r = _core.TrackingReference()
        r.p_world = _vector(reference.p_world, 3)
        r.v_world = _vector(reference.v_world, 3)
        r.a_world = _vector(reference.a_world, 3)
        r.j_world = _vector(reference.j_world, 3)
        r.heading_rad = float(reference.heading_rad)
        r.heading_rate_rad_s = float(reference.heading_rate_rad_s)
        c = self._controller.update(s, r)
        return AttitudeCommand(
            float(c.thrust_n),
            np.asarray(c.omega_body_rad_s),
            np.asarray(c.q_world_body_des),
            np.asarray(c.a_thrust_world_mps2),
            float(c.tilt_des_rad),
            ControlStatus(int(c.status)),
            bool(c.tilt_limited),
            bool(c.thrust_limited),
        )


class RateController:
    """The autopilot's body-rate loop: P + clamped I (frozen while the mixer saturates) + D on
    the measurement, times the inertia, plus the gyroscopic torque."""

    def __init__(
        self,
        settings: RateControllerSettings = RateControllerSettings(),
        vehicle: MultirotorSettings = MultirotorSettings(),
    ):
        self.settings = settings
        self._controller = _core.RateController(settings.native(), vehicle.native())

    def update(
        self,
        omega_body_cmd: ArrayLike,
        omega_body_meas: ArrayLike,
        dt_s: float,
        saturated: bool = False,
    ) -> RateCommand:
        c = self._controller.update(
            _vector(omega_body_cmd, 3),
            _vector(omega_body_meas, 3),
            positive(dt_s, "dt_s"),
            bool(saturated),
        )
        return RateCommand(np.asarray(c.torque_body_nm), bool(c.invalid_input))

    def reset(self) -> None:
        self._controller.reset()


class Mixer:
    """Collective thrust and body torques to rotor speeds by the allocation matrix of the
    vehicle's rotors; when a rotor saturates, roll and pitch are kept first, then the thrust,
    then yaw."""

    def __init__(self, vehicle: MultirotorSettings = MultirotorSettings()):
        self._mixer = _core.Mixer(vehicle.native())

    @property
    def allocation(self) -> FloatArray:
        """4 x n: rotor thrusts (N) to (thrust N, torque x, y, z N m)."""
        return np.asarray(self._mixer.allocation)

    def mix(self, thrust_n: float, torque_body_nm: ArrayLike) -> MixerOutput:
        o = self._mixer.mix(float(thrust_n), _vector(torque_body_nm, 3))
        return MixerOutput(
            np.asarray(o.rotor_speed_cmd_rad_s),
            np.asarray(o.rotor_thrust_n),
            np.asarray(o.achieved),
            bool(o.roll_pitch_limited),
            bool(o.thrust_limited),
            bool(o.yaw_limited),
        )
