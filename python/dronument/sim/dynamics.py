# SPDX-License-Identifier: BSD-3-Clause
"""Multirotor dynamics: the rigid body with rotors, motors, drag and ground effect (RK4 in C++),
the stack-effect wind of a building with gusts, and contact of the guarded airframe with a world.

Frames: world z up (the floor at a given height), body x forward, y left, z up along the rotor
axes. Rotor commands are speeds in rad/s, saturated to the motors' range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from dronument import _core
from dronument.core.arrays import FloatArray, points, positive
from dronument.core.settings import build_settings, to_native
from dronument.sim.world import World

NO_FLOOR = -math.inf


@dataclass(frozen=True)
class MultirotorSettings:
    """Mirror of the C++ ``MultirotorParams`` (SI units): the paper's 5 kg platform (1.5 kg
    payload), an X quadrotor with 14" propellers on 0.30 m arms inside a 0.9 m guard; hover takes
    55 % of the maximum thrust."""

    mass_kg: float = 5.0
    inertia_body_kg_m2: tuple[float, float, float] = (0.10, 0.10, 0.18)
    rotor_count: int = 4
    arm_length_m: float = 0.30
    first_rotor_azimuth_rad: float = 0.7853981633974483
    rotor_height_m: float = 0.05
    first_rotor_spin: int = 1
    thrust_coefficient_n_per_rad2_s2: float = 2.23e-5
    torque_coefficient_m: float = 0.016
    motor_time_constant_s: float = 0.03
    min_rotor_speed_rad_s: float = 80.0
    max_rotor_speed_rad_s: float = 1000.0
    propeller_radius_m: float = 0.178
    rotor_drag_n_s_per_m_rad: float = 1.0e-4
    body_drag_linear_n_s_per_m: tuple[float, float, float] = (0.05, 0.05, 0.05)
    body_drag_quadratic_n_s2_per_m2: tuple[float, float, float] = (0.06, 0.06, 0.18)
    ground_effect_max_gain: float = 1.3
    guard_radius_m: float = 0.45
    guard_height_m: float = 0.15
    rest_height_m: float = 0.20
    floor_friction: float = 0.6
    max_touchdown_speed_mps: float = 2.0
    power_efficiency: float = 0.75
    gravity_mps2: float = 9.81

    def native(self) -> _core.MultirotorParams:
        """The C++ params struct."""
        return to_native(self, _core.MultirotorParams())

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "MultirotorSettings":
        return build_settings(cls, settings, "multirotor")


@dataclass(frozen=True)
class MultirotorState:
    """Centre of mass in the world frame, attitude q_world_body as (w, x, y, z), body rates and
    rotor speeds."""

    p_world: FloatArray
    v_world: FloatArray
    q_world_body: FloatArray
    omega_body: FloatArray
    rotor_speed_rad_s: FloatArray


@dataclass(frozen=True)
class MultirotorRun:
    """The states after each step of :meth:`Multirotor.run`, one row per step; fewer rows than
    commands when a collision ended the run."""

    t_s: FloatArray
    p_world: FloatArray
    v_world: FloatArray
    q_world_body: FloatArray
    omega_body: FloatArray
    rotor_speed_rad_s: FloatArray
    collision: _core.Collision | None


class WindField:
    """Steady flow from a building's openings (point sources and sinks behind doors and windows)
    plus seeded Ornstein-Uhlenbeck gusts; the same seed gives the same gusts."""

    def __init__(self, params: _core.WindFieldParams | None = None):
        self._field = _core.WindField(params if params is not None else _core.WindFieldParams())

    @classmethod
    def church_stack_effect(
        cls, flow_m3_s: float = 8.0, gust_sigma_mps: float = 0.0, seed: int = 0
    ) -> "WindField":
        """The default church: air enters at the doors and leaves at the clerestory windows."""
        return cls(_core.church_stack_effect(flow_m3_s, gust_sigma_mps, seed))

    def steady_at(self, p_world: ArrayLike) -> FloatArray:
        """Steady wind (m/s, world frame) at N x 3 points."""
        return np.asarray(self._field.steady_at(points(p_world, "p_world", allow_single=True)))

    @property
    def gust_world_mps(self) -> FloatArray:
        return np.asarray(self._field.gust_world_mps)

    def advance(self, dt_s: float) -> None:
        self._field.advance(positive(dt_s, "dt_s"))

    def gusts(self, count: int, dt_s: float) -> FloatArray:
        """The next `count` gusts at steps of `dt_s`, count x 3."""
        return np.asarray(self._field.gusts(int(count), positive(dt_s, "dt_s")))

    def reset(self, seed: int) -> None:
        self._field.reset(int(seed))


class ContactMonitor:
    """Detects the guard (a short cylinder around the rotor plane) touching a solid of `world`;
    standing on the floor is not a contact, a touchdown faster than the legs take is."""

    def __init__(self, world: World, settings: MultirotorSettings = MultirotorSettings()):
        self._world = world
        self._monitor = _core.ContactMonitor(world._world, settings.native())

    def check(self, vehicle: "Multirotor", floor_height_m: float = NO_FLOOR):
        """The first collision at the vehicle's state (a ``Collision``), or None."""
        return self._monitor.check(vehicle._vehicle, floor_height_m)


class Multirotor:
    """A multirotor stepped by RK4 in C++ (one call per step, or :meth:`run` for a batch)."""

    def __init__(self, settings: MultirotorSettings = MultirotorSettings()):
        self.settings = settings
        self._vehicle = _core.Multirotor(settings.native())

    @property
    def state(self) -> MultirotorState:
        s = self._vehicle.state
        return MultirotorState(
            np.asarray(s.p_world),
            np.asarray(s.v_world),
            np.asarray(s.q_world_body),
            np.asarray(s.omega_body),
            np.asarray(s.rotor_speed_rad_s),
        )

    def set_state(
        self,
        p_world: ArrayLike = (0.0, 0.0, 0.0),
        v_world: ArrayLike = (0.0, 0.0, 0.0),
        q_world_body: ArrayLike = (1.0, 0.0, 0.0, 0.0),
        omega_body: ArrayLike = (0.0, 0.0, 0.0),
        rotor_speed_rad_s: ArrayLike | None = None,
    ) -> None:
        """Sets the state; rotor speeds default to the hover speed."""
        s = _core.MultirotorState()
        s.p_world, s.v_world, s.omega_body = p_world, v_world, omega_body
        s.q_world_body = q_world_body
        s.rotor_speed_rad_s = (
            self.hover_command() if rotor_speed_rad_s is None else rotor_speed_rad_s
        )
        self._vehicle.set_state(s)

    @property
    def time_s(self) -> float:
        return float(self._vehicle.time_s)

    @property
    def on_floor(self) -> bool:
        return bool(self._vehicle.on_floor)

    @property
    def rotor_positions_body(self) -> FloatArray:
        return np.asarray(self._vehicle.rotor_positions_body)

    @property
    def rotor_spins(self) -> FloatArray:
        """+1 counter-clockwise, -1 clockwise about z_body."""
        return np.asarray(self._vehicle.rotor_spins)

    def hover_command(self) -> FloatArray:
        return np.asarray(self._vehicle.hover_command())

    def outputs(self) -> _core.MultirotorOutputs:
        """Forces, specific force (IMU), acceleration and power under the last command."""
        return self._vehicle.outputs()

    def step(
        self,
        dt_s: float,
        rotor_speed_cmd_rad_s: ArrayLike,
        wind_world_mps: ArrayLike = (0.0, 0.0, 0.0),
        floor_height_m: float = NO_FLOOR,
    ) -> None:
        self._vehicle.step(
            dt_s, np.asarray(rotor_speed_cmd_rad_s, dtype=float), wind_world_mps, floor_height_m
        )

    def run(
        self,
        commands: ArrayLike,
        dt_s: float,
        *,
        wind: WindField | None = None,
        wind_world_mps: ArrayLike = (0.0, 0.0, 0.0),
        floor_height_m: float = NO_FLOOR,
        contact: ContactMonitor | None = None,
    ) -> MultirotorRun:
        """Steps once per row of `commands` (steps x rotors, rad/s), the GIL released."""
        array = np.ascontiguousarray(commands, dtype=np.float64)
        if array.ndim != 2:
            raise ValueError(f"commands must be steps x rotors, got shape {array.shape}")
        r = self._vehicle.run(
            array,
            dt_s,
            wind._field if wind is not None else None,
            wind_world_mps,
            floor_height_m,
            contact._monitor if contact is not None else None,
        )
        return MultirotorRun(
            *(
                np.array(getattr(r, k))
                for k in ("t_s", "p_world", "v_world", "q_world_body", "omega_body")
            ),
            np.array(r.rotor_speed_rad_s),
            r.collision,
        )
