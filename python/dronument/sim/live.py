# SPDX-License-Identifier: BSD-3-Clause
"""Sensors generated as a flight goes: every stream of :func:`simulate_flight`, polled step by
step from the true states so far (a :class:`StateHistory` filled from the dynamics, or a
prescribed trajectory). Over a closed span the messages are exactly the batch streams."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument import _core
from dronument.sim.dynamics import Multirotor
from dronument.sim.flight import SensorConfig, WorldEffects, round_to_ns
from dronument.sim.trajectory import FlightTrajectory
from dronument.sim.world import World

FloatArray = NDArray[np.float64]


class StateHistory:
    """True states appended at increasing times (t, p_world, v_world, a_world, q_world_body as
    (w, x, y, z), omega_body, specific_force_body), interpolated for every beam's pose: linearly,
    and by slerp for the attitude. States older than `horizon_s` before the newest are dropped."""

    def __init__(self, horizon_s: float = 5.0):
        self._history = _core.StateHistory(float(horizon_s))

    def append(
        self,
        t_s: float,
        p_world: ArrayLike,
        v_world: ArrayLike,
        a_world: ArrayLike,
        q_world_body: ArrayLike,
        omega_body: ArrayLike,
        specific_force_body: ArrayLike,
    ) -> None:
        """One state; time must increase and every value be finite (else ValueError)."""
        self._history.append(
            float(t_s),
            *(
                np.asarray(x, np.float64)
                for x in (p_world, v_world, a_world, q_world_body, omega_body, specific_force_body)
            ),
        )

    def append_many(
        self,
        t_s: ArrayLike,
        p_world: ArrayLike,
        v_world: ArrayLike,
        a_world: ArrayLike,
        q_world_body: ArrayLike,
        omega_body: ArrayLike,
        specific_force_body: ArrayLike,
    ) -> None:
        """N states at once: `t_s` N, the vectors N x 3, `q_world_body` N x 4."""
        self._history.append_many(
            np.asarray(t_s, np.float64).reshape(-1),
            *(
                np.ascontiguousarray(x, np.float64).reshape(-1, cols)
                for x, cols in (
                    (p_world, 3),
                    (v_world, 3),
                    (a_world, 3),
                    (q_world_body, 4),
                    (omega_body, 3),
                    (specific_force_body, 3),
                )
            ),
        )

    def append_vehicle(self, vehicle: Multirotor) -> None:
        """The vehicle's current state, its true acceleration and specific force."""
        s, out = vehicle.state, vehicle.outputs()
        self.append(
            vehicle.time_s,
            s.p_world,
            s.v_world,
            out.a_world_mps2,
            s.q_world_body,
            s.omega_body,
            out.specific_force_body_mps2,
        )

    def __len__(self) -> int:
        return len(self._history)

    @property
    def horizon_s(self) -> float:
        return self._history.horizon_s

    @property
    def t_begin_s(self) -> float:
        return self._history.t_begin

    @property
    def t_end_s(self) -> float:
        return self._history.t_end


@dataclass(frozen=True)
class SensorMessages:
    """The messages of one poll, per stream (any may be empty), stamped and typed as a
    :class:`~dronument.io.Flight` carries them (times rounded to whole nanoseconds, ranges
    float32)."""

    scan_stamp_s: FloatArray
    scan_range_m: NDArray[np.float32]
    scan_angle_min_rad: float
    scan_angle_increment_rad: float
    scan_time_increment_s: float
    range_down_stamp_s: FloatArray
    range_down_m: NDArray[np.float32]
    range_up_stamp_s: FloatArray
    range_up_m: NDArray[np.float32]
    imu: list[dict[str, FloatArray]]
    depth_stamp_s: FloatArray
    depth_m: NDArray[np.float32]


States = Union[StateHistory, FlightTrajectory, Multirotor]


class LiveSensors:
    """Every sensor of :class:`SensorConfig` in `world` (changed by `effects`), generated
    incrementally with the random numbers of :func:`simulate_flight` for `seed`. With `t1_s`
    (the end of the flight), polling up to it gives exactly simulate_flight's streams; without,
    the streams run on."""

    def __init__(
        self,
        world: World,
        sensors: SensorConfig = SensorConfig(),
        effects: WorldEffects = WorldEffects(),
        seed: int = 0,
        t0_s: float = 0.0,
        t1_s: float | None = None,
    ):
        self.sensors, self.effects = sensors, effects
        self._world = effects.apply(world)
        self._suite = _core.SensorSuite(
            self._world._world,
            sensors.native(),
            int(seed),
            effects.walker_array(),
            float(effects.dust_probability),
            float(t0_s),
            math.inf if t1_s is None else float(t1_s),
        )
        self._own_history: StateHistory | None = None
        self._trajectory: tuple[FlightTrajectory, _core.Trajectory] | None = None

    def poll(self, states: States, t_now_s: float | None = None) -> SensorMessages:
        """The messages completed by `t_now_s` (a scan once its revolution has ended, readings
        and images at their stamps). `states`: a StateHistory, a FlightTrajectory, or a
        Multirotor whose current state is appended to the sensors' own history (`t_now_s`
        defaults to its time). ValueError if time goes back or the states do not reach it."""
        if isinstance(states, Multirotor):
            if self._own_history is None:
                self._own_history = StateHistory()
            self._own_history.append_vehicle(states)
            source = self._own_history._history
            t_now_s = states.time_s if t_now_s is None else t_now_s
        elif isinstance(states, StateHistory):
            source = states._history
        elif isinstance(states, FlightTrajectory):
            if self._trajectory is None or self._trajectory[0] is not states:
                self._trajectory = (states, states.native())  # converted once, not every poll
            source = self._trajectory[1]
        else:
            raise TypeError(
                f"poll takes a StateHistory, FlightTrajectory or Multirotor, not {type(states)}"
            )
        if t_now_s is None:
            raise ValueError("poll needs t_now_s")
        out = self._suite.poll(source, float(t_now_s))
        return SensorMessages(
            scan_stamp_s=round_to_ns(out["scan_stamp_s"]),
            scan_range_m=np.asarray(out["scan_range_m"]),
            scan_angle_min_rad=float(out["scan_angle_min_rad"]),
            scan_angle_increment_rad=float(out["scan_angle_increment_rad"]),
            scan_time_increment_s=float(out["scan_time_increment_s"]),
            range_down_stamp_s=round_to_ns(out["range_down_stamp_s"]),
            range_down_m=np.asarray(out["range_down_m"], np.float32),
            range_up_stamp_s=round_to_ns(out["range_up_stamp_s"]),
            range_up_m=np.asarray(out["range_up_m"], np.float32),
            imu=[
                {k: (round_to_ns(v) if k == "stamp_s" else np.asarray(v)) for k, v in d.items()}
                for d in out["imu"]
            ],
            depth_stamp_s=round_to_ns(out["depth_stamp_s"]),
            depth_m=np.asarray(out["depth_m"]),
        )
