# SPDX-License-Identifier: BSD-3-Clause
"""The closed loop (paper, "Control Architecture"): the multirotor flies in the world, its
sensors measure the flown states, the full localization turns their messages into the estimate
and the controllers act on that estimate, lockstep at the dynamics rate (500 Hz; controller
100 Hz). Ground truth drives the dynamics and the sensors and is recorded for evaluation; it
never reaches the controllers. The same seed gives identical records."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Optional, Union

import numpy as np
from numpy.typing import NDArray

from dronument import _core
from dronument.control.attitude import (
    ControlStatus,
    RateControllerSettings,
    So3ControllerSettings,
)
from dronument.control.references import ReferenceLimits, check_reference
from dronument.localization.settings import LocalizerSettings, PipelineSettings, TargetSettings
from dronument.localization.status import FusedStatus
from dronument.map.localization_map import LocalizationMap, octree_of
from dronument.sim.dynamics import MultirotorSettings, WindField
from dronument.sim.flight import SensorConfig, WorldEffects
from dronument.sim.trajectory import FlightTrajectory
from dronument.sim.world import World

FloatArray = NDArray[np.float64]


@dataclass
class ClosedLoopResult:
    """Per control period (100 Hz): the true state (evaluation only), the estimate the
    controllers read, the desired reference and the one tracked, the rotor commands and the
    statuses; positions in the map frame, velocities in the world (= map) axes."""

    t_s: FloatArray
    p_true_map: FloatArray  #: N x 3
    v_true: FloatArray
    yaw_true_rad: FloatArray
    p_est_map: FloatArray
    v_est: FloatArray
    yaw_est_rad: FloatArray
    estimate_valid: NDArray[np.bool_]
    p_des_map: FloatArray  #: the desired trajectory
    yaw_des_rad: FloatArray
    p_ref_map: FloatArray  #: what the controller tracked (the desired one without a tracker)
    yaw_ref_rad: FloatArray
    rotor_speed_cmd_rad_s: FloatArray  #: N x rotors
    control_status: NDArray[np.int32]  #: ControlStatus values
    tilt_limited: NDArray[np.bool_]
    thrust_limited: NDArray[np.bool_]
    mixer_saturated: NDArray[np.bool_]
    fused_status: NDArray[np.int32]  #: FusedStatus values
    collision: Optional[_core.Collision]
    rest_z_map: float  #: height of the vehicle at rest on the floor (map frame)

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def tracked(self) -> NDArray[np.bool_]:
        """Records whose desired pose is above resting height: the tracking metrics' span (a
        landing reference presses on through the floor until touchdown, where the vehicle
        rightly does not follow)."""
        return self.p_des_map[:, 2] > self.rest_z_map

    @property
    def tracking_error_m(self) -> FloatArray:
        """|true - desired| position per tracked record (m)."""
        k = self.tracked
        return np.linalg.norm(self.p_true_map[k] - self.p_des_map[k], axis=1)

    @property
    def tracking_rmse_m(self) -> float:
        """RMS of the true position's distance from the desired one (tracked records)."""
        return float(np.sqrt(np.mean(self.tracking_error_m**2)))

    @property
    def tracking_max_m(self) -> float:
        return float(self.tracking_error_m.max())

    @property
    def heading_rmse_deg(self) -> float:
        """RMS of the true heading's difference from the desired one (tracked records)."""
        k = self.tracked
        d = np.angle(np.exp(1j * (self.yaw_true_rad[k] - self.yaw_des_rad[k])))
        return float(np.degrees(np.sqrt(np.mean(d**2))))

    @property
    def fused_error_m(self) -> FloatArray:
        """|estimate - true| position per record (m)."""
        return np.linalg.norm(self.p_est_map - self.p_true_map, axis=1)

    @property
    def fused_rmse_m(self) -> float:
        """RMS of the estimate's position error (the localization in the loop)."""
        return float(np.sqrt(np.mean(self.fused_error_m**2)))

    def invalid_input_count(self) -> int:
        """Control periods whose estimate was not finite (the controller's safe command)."""
        return int(np.sum(self.control_status == ControlStatus.INVALID_INPUT))

    def fused_status_names(self) -> list[str]:
        return [FusedStatus(int(s)).name.lower() for s in self.fused_status]


class ClosedLoop:
    """Fly `reference` (the desired trajectory, map frame) in `world` with the full localization
    on `lmap` in the loop. The vehicle starts at rest at the reference's first pose (on the
    floor for a takeoff), the localizer from that known pose within
    ``dronument.eval.experiments.TAKEOFF_SIGMA`` (the C++ default). A reference
    that `check_reference` refuses (through a wall, beyond the limits) raises ValueError before
    anything flies. `wind`: a WindField (its parameters and seed are copied), else still air.
    The sensors and the localizer draw from `seed`."""

    def __init__(
        self,
        world: World,
        lmap: LocalizationMap,
        reference: FlightTrajectory,
        vehicle: MultirotorSettings = MultirotorSettings(),
        sensors: SensorConfig = SensorConfig(),
        effects: WorldEffects = WorldEffects(),
        wind: Optional[WindField] = None,
        seed: int = 0,
        limits: ReferenceLimits = ReferenceLimits(),
        so3: So3ControllerSettings = So3ControllerSettings(),
        rate: RateControllerSettings = RateControllerSettings(),
        localization: Union[PipelineSettings, dict[str, Any], None] = None,
        global_localization: Union[LocalizerSettings, dict[str, Any], None] = None,
    ):
        if not isinstance(lmap, LocalizationMap):
            raise ValueError("the closed loop needs a prepared LocalizationMap (prepare_map)")
        check_reference(reference, octree_of(lmap), limits)
        if isinstance(localization, dict):
            localization = PipelineSettings.from_dict(localization)
        if isinstance(global_localization, dict):
            global_localization = LocalizerSettings.from_dict(global_localization)
        pipeline = (localization or PipelineSettings()).native(
            global_localization or LocalizerSettings(), TargetSettings()
        )
        shift = np.asarray(lmap.origin_shift_m, np.float64)
        p0 = reference.p_world[0]
        params = _core.ClosedLoopParams()
        params.map_origin_world_m = shift
        params.floor_height_world_m = lmap.ground_z(float(p0[0]), float(p0[1])) + float(shift[2])
        params.vehicle = vehicle.native()
        params.sensors = sensors.native()
        params.pipeline = pipeline
        params.so3 = so3.native()
        params.rate = rate.native()
        if wind is not None:
            params.wind = wind._field.params
        self.reference, self.seed = reference, int(seed)
        self.rest_z_map = params.floor_height_world_m + vehicle.rest_height_m - float(shift[2])
        self._world = effects.apply(world)
        self._octree = octree_of(lmap)
        self._points = np.ascontiguousarray(lmap.points_m, np.float64)
        self._loop = _core.ClosedLoop(
            self._world._world,
            effects.walker_array(),
            float(effects.dust_probability),
            self._octree._map,
            self._points,
            reference.native(),
            params,
            self.seed,
        )

    @property
    def t_s(self) -> float:
        """The loop's time (s, the reference's clock)."""
        return float(self._loop.t_s)

    @property
    def t_end_s(self) -> float:
        return float(self.reference.t_s[-1])

    @property
    def collision(self) -> Optional[_core.Collision]:
        return self._loop.collision

    @property
    def p_est_map(self) -> FloatArray:
        """The estimate the controllers read next (map frame)."""
        return np.asarray(self._loop.p_est_map)

    def step(self) -> bool:
        """One dynamics step (2 ms); False once a collision has ended the flight."""
        return bool(self._loop.step())

    def run(
        self,
        until_s: Optional[float] = None,
        callback: Optional[Callable[["ClosedLoop"], Any]] = None,
        callback_rate_hz: float = 10.0,
    ) -> ClosedLoopResult:
        """Fly until `until_s` (default: the reference's end) or a collision; `callback(self)`
        every 1 / `callback_rate_hz` s of flight (a script's hook: plots, progress, commands)."""
        t_end = self.t_end_s if until_s is None else float(until_s)
        if not math.isfinite(t_end):
            raise ValueError(f"until_s must be finite, got {until_s}")
        if callback is None:
            self._loop.run_until(t_end)
        else:
            if not callback_rate_hz > 0:
                raise ValueError(f"callback_rate_hz must be positive, got {callback_rate_hz}")
            period = 1.0 / callback_rate_hz
            while self.t_s < t_end - 1e-9 and self.collision is None:
                self._loop.run_until(min(self.t_s + period, t_end))
                callback(self)
        return self.result()

    def result(self) -> ClosedLoopResult:
        """The records so far."""
        c = self._loop.records()
        c["rotor_speed_cmd_rad_s"] = c["rotor_speed_cmd_rad_s"][:, : self._loop.rotor_count]
        return ClosedLoopResult(**c, collision=self._loop.collision, rest_z_map=self.rest_z_map)
