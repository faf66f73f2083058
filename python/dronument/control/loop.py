# SPDX-License-Identifier: BSD-3-Clause
"""The closed loop (paper, "Control Architecture"): the multirotor flies in the world, its
sensors measure the flown states, the full localization turns their messages into the estimate
and the controllers act on that estimate, lockstep at the dynamics rate (500 Hz; controller
100 Hz). Ground truth drives the dynamics and the sensors and is recorded for evaluation; it
never reaches the controllers. The same seed gives identical records."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Optional, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dronument import _core
from dronument.control.attitude import (
    ControlStatus,
    RateControllerSettings,
    So3ControllerSettings,
)
from dronument.control.references import ReferenceLimits, check_reference
from dronument.control.tracker import AxisLimits, QpStatus, TrackerSettings
from dronument.core.enums import LabelledEnum
from dronument.localization.settings import LocalizerSettings, PipelineSettings, TargetSettings
from dronument.localization.status import FusedStatus
from dronument.map.localization_map import LocalizationMap, octree_of
from dronument.safety.settings import BatterySettings, SafetySettings
from dronument.safety.status import OperatorCommand, SafetyAction, SafetyState
from dronument.sim.dynamics import MultirotorSettings, WindField
from dronument.sim.flight import SensorConfig, WorldEffects
from dronument.sim.trajectory import FlightTrajectory
from dronument.sim.world import World

FloatArray = NDArray[np.float64]


class ReferenceStage(LabelledEnum):
    """Mirrors the C++ ``ReferenceStage``: what turns the desired trajectory into the
    controller's reference."""

    MPC = 0  # the MPC tracker (the paper's architecture)
    DIRECT = 1  # the desired trajectory itself


class FlightPhase(LabelledEnum):
    """Mirrors the C++ ``FlightPhase``: on the floor before takeoff (motors idling, controller
    off), flying, or landed (touchdown detected, motors stopped)."""

    GROUNDED = 0
    FLYING = 1
    LANDED = 2


class FlightEnd(LabelledEnum):
    """Mirrors the C++ ``FlightEnd``: how a closed-loop flight ended."""

    FLYING = 0  # not ended (the reference's end reached, or stopped by the caller)
    COLLISION = 1  # the guarded airframe touched the world
    TOUCHDOWN = 2  # touchdown detected on a landing reference; motors stopped
    DISARMED = 3  # the supervisor stopped the motors and the vehicle lies on the floor


class FaultKind(LabelledEnum):
    """Mirrors the C++ ``FaultKind``: what a fault drill breaks, and what its size means."""

    STREAM_LOSS = 0  # the stream's messages stop
    STREAM_FREEZE = 1  # messages keep coming with the last healthy values
    STREAM_BLANK = 2  # messages without a valid value (NaN)
    ESTIMATE_DRIFT = 3  # the estimate walks off at `size` m/s along `direction`
    ESTIMATE_JUMP = 4  # the estimate jumps `size` m along `direction`
    ESTIMATE_NAN = 5  # the estimate is not finite
    COVARIANCE_GROWTH = 6  # the reported position covariance trace grows `size` m^2/s
    BATTERY_SAG = 7  # `size` ohm of extra internal resistance (a damaged cell)
    MOTOR_LOSS = 8  # rotor `rotor` loses `size` (0..1) of its thrust
    REFERENCE_RUNAWAY = 9  # the desired trajectory runs off along `direction` at `size` m/s
    STREAM_RATE_DROP = 10  # the stream delivers only a `size` (0..1) share of its messages
    FALSE_FIX = 11  # the localizer itself jumps `size` m along `direction` (a false fix)


class SensorStream(LabelledEnum):
    """Mirrors the C++ ``SensorStream``."""

    LIDAR = 0
    IMU = 1
    RANGE_DOWN = 2
    RANGE_UP = 3
    DEPTH = 4


STREAM_FAULTS = (
    FaultKind.STREAM_LOSS,
    FaultKind.STREAM_FREEZE,
    FaultKind.STREAM_BLANK,
    FaultKind.STREAM_RATE_DROP,
)

#: The MPC's limits over the reference limits: a reference `check_reference` accepts stays
#: within the tracker's boxes, so the tracker follows it rather than clipping it.
TRACKER_MARGIN = 1.2


def tracker_for(limits: ReferenceLimits = ReferenceLimits()) -> TrackerSettings:
    """The closed loop's MPC settings: the anchor's horizon and weights, velocity and
    acceleration boxes at ``TRACKER_MARGIN`` times what `limits` lets a reference ask (per axis),
    the control manager's jerk, snap and heading limits."""
    base = TrackerSettings()
    m, a = TRACKER_MARGIN, limits.acceleration_mps2 * TRACKER_MARGIN
    return replace(
        base,
        horizontal=AxisLimits(m * limits.horizontal_speed_mps, a),
        ascending=AxisLimits(m * limits.ascending_speed_mps, a),
        descending=AxisLimits(m * limits.descending_speed_mps, a),
    )


@dataclass
class ClosedLoopResult:
    """Per control period (100 Hz): the true state (evaluation only), the estimate the
    controllers read, the desired reference and the one tracked (position to jerk), the SO(3)
    command, the rotor commands and speeds, the MPC's statuses and predicted horizons; positions
    in the map frame, velocities in the world (= map) axes."""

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
    v_ref: FloatArray
    a_ref: FloatArray
    j_ref: FloatArray
    yaw_ref_rad: FloatArray
    thrust_cmd_n: FloatArray  #: the SO(3) controller's collective thrust
    tilt_des_rad: FloatArray  #: its desired tilt
    tilt_true_rad: FloatArray  #: the flown tilt (evaluation only)
    omega_cmd_body_rad_s: FloatArray  #: its body-rate command, N x 3
    rotor_speed_cmd_rad_s: FloatArray  #: N x rotors
    rotor_speed_rad_s: FloatArray  #: the motors' true speeds, N x rotors
    control_status: NDArray[np.int32]  #: ControlStatus values
    tilt_limited: NDArray[np.bool_]
    thrust_limited: NDArray[np.bool_]
    mixer_saturated: NDArray[np.bool_]
    fused_status: NDArray[np.int32]  #: FusedStatus values
    phase: NDArray[np.int32]  #: FlightPhase values
    safety_action: NDArray[np.int32]  #: the supervisor's SafetyAction per record
    safety_state: NDArray[np.int32]  #: its SafetyState
    safety_demanded: NDArray[np.int32]  #: the action the active causes demand
    safety_checks: NDArray[np.int64]  #: bit SafetyCheck set for each active check
    obstacle_distance_m: FloatArray  #: the obstacle check's distance ahead (inf: none)
    stopping_distance_m: FloatArray  #: ... and the stopping distance it was held to
    mcl_disagreement_m: FloatArray  #: the estimate against the converged MCL (m)
    battery_soc: FloatArray  #: the battery's state of charge
    tracker_status: NDArray[np.int32]  #: N x 4 QpStatus values (x, y, z, heading)
    tracker_iterations: NDArray[np.int32]  #: the four QPs' iterations per update
    tracker_solve_s: FloatArray  #: the four QPs' solve time per update
    horizons: FloatArray  #: N x steps x 4 predicted (x, y, z, heading); steps 0 when direct
    horizon_times_s: FloatArray  #: the horizon's times after each record's time
    collision: Optional[_core.Collision]
    end: FlightEnd
    touchdown_t_s: float  #: NaN unless touchdown ended the flight
    rest_z_map: float  #: height of the vehicle at rest on the floor (map frame)
    tags: list[dict[str, Any]] = field(default_factory=list)  #: `ClosedLoop.tag` entries

    def __len__(self) -> int:
        return len(self.t_s)

    @property
    def tracked(self) -> NDArray[np.bool_]:
        """Records in flight (not waiting on the floor before takeoff, not landed): the
        tracking metrics' span."""
        return self.phase == FlightPhase.FLYING

    @property
    def p_des_reachable_map(self) -> FloatArray:
        """The desired positions with heights below resting height raised to it: a landing
        reference presses on through the floor until touchdown, where the vehicle should stand
        right under it."""
        p = self.p_des_map.copy()
        p[:, 2] = np.maximum(p[:, 2], self.rest_z_map)
        return p

    @property
    def tracking_error_m(self) -> FloatArray:
        """|true - desired| position per tracked record (m; desired raised to the floor)."""
        k = self.tracked
        return np.linalg.norm(self.p_true_map[k] - self.p_des_reachable_map[k], axis=1)

    @property
    def tracking_rmse_m(self) -> float:
        """RMS of the true position's distance from the desired one (tracked records; NaN when
        none was tracked)."""
        e = self.tracking_error_m
        return float(np.sqrt(np.mean(e**2))) if len(e) else float("nan")

    @property
    def tracking_max_m(self) -> float:
        e = self.tracking_error_m
        return float(e.max()) if len(e) else float("nan")

    @property
    def heading_rmse_deg(self) -> float:
        """RMS of the true heading's difference from the desired one (tracked records)."""
        k = self.tracked
        d = np.angle(np.exp(1j * (self.yaw_true_rad[k] - self.yaw_des_rad[k])))
        return float(np.degrees(np.sqrt(np.mean(d**2)))) if len(d) else float("nan")

    @property
    def fused_error_m(self) -> FloatArray:
        """|estimate - true| position per record (m)."""
        return np.linalg.norm(self.p_est_map - self.p_true_map, axis=1)

    @property
    def fused_rmse_m(self) -> float:
        """RMS of the estimate's position error in flight (the localization in the loop; the
        tracked records)."""
        e = self.fused_error_m[self.tracked]
        return float(np.sqrt(np.mean(e**2))) if len(e) else float("nan")

    @property
    def airborne(self) -> NDArray[np.bool_]:
        """Tracked records with the vehicle truly off the floor (5 cm above resting height;
        evaluation only): the span of the in-air localization figure."""
        return self.tracked & (self.p_true_map[:, 2] > self.rest_z_map + 0.05)

    @property
    def fused_airborne_rmse_m(self) -> float:
        """RMS of the estimate's position error in the air (not on the floor before the
        touchdown is detected)."""
        e = self.fused_error_m[self.airborne]
        return float(np.sqrt(np.mean(e**2))) if len(e) else float("nan")

    @property
    def fused_max_m(self) -> float:
        e = self.fused_error_m[self.tracked]
        return float(e.max()) if len(e) else float("nan")

    def invalid_input_count(self) -> int:
        """Control periods whose estimate was not finite (the controller's safe command)."""
        return int(np.sum(self.control_status == ControlStatus.INVALID_INPUT))

    def fused_status_names(self) -> list[str]:
        return [FusedStatus(int(s)).name.lower() for s in self.fused_status]

    @property
    def weight_n(self) -> float:
        """Hover thrust (N): the median commanded thrust while the reference stands still in
        the air, the scale of the thrust plots."""
        still = self.tracked & (np.linalg.norm(self.v_ref, axis=1) < 1e-3)
        return float(np.median(self.thrust_cmd_n[still] if still.any() else self.thrust_cmd_n))

    def reactions(self) -> list[tuple[float, str]]:
        """(time, action) whenever the supervisor's verdict changed (warnings included)."""
        a = self.safety_action
        changed = np.flatnonzero(np.r_[a[:1] != SafetyAction.NONE, a[1:] != a[:-1]])
        return [(float(self.t_s[k]), SafetyAction(int(a[k])).label) for k in changed]

    @property
    def disarm_height_m(self) -> float:
        """True height above resting height when the supervisor first disarmed (evaluation
        only; NaN without a disarm): a disarm aloft drops the vehicle."""
        k = np.flatnonzero(self.safety_action == SafetyAction.DISARM)
        return float(self.p_true_map[k[0], 2] - self.rest_z_map) if len(k) else float("nan")

    def softened_share(self) -> float:
        """Share of the MPC's QPs solved soft (boxes unmet at some horizon sample)."""
        if self.tracker_status.size == 0:
            return 0.0
        return float(np.mean(self.tracker_status == QpStatus.SOFTENED))

    def saturated_share(self) -> float:
        """Share of control periods with the mixer, thrust or tilt saturated."""
        return float(np.mean(self.mixer_saturated | self.thrust_limited | self.tilt_limited))

    def summary(self) -> dict[str, Any]:
        """The flight's figures: tracking (true vs desired), heading, localization, the end."""
        return {
            "tracking_rmse_m": self.tracking_rmse_m,
            "tracking_max_m": self.tracking_max_m,
            "heading_rmse_deg": self.heading_rmse_deg,
            "fused_rmse_m": self.fused_rmse_m,
            "fused_max_m": self.fused_max_m,
            "fused_airborne_rmse_m": self.fused_airborne_rmse_m,
            "collisions": 0 if self.collision is None else 1,
            "end": self.end.label,
            "touchdown_t_s": None if math.isnan(self.touchdown_t_s) else self.touchdown_t_s,
            "invalid_estimates": self.invalid_input_count(),
            "reactions": self.reactions(),
            "disarm_height_m": None if math.isnan(self.disarm_height_m) else self.disarm_height_m,
            "saturated_share": self.saturated_share(),
            "mpc_softened_share": self.softened_share(),
            "mpc_solve_median_s": float(np.median(self.tracker_solve_s))
            if len(self)
            else float("nan"),
        }

    def save(self, path: Union[str, Path]) -> Path:
        """Every column and the MPC horizons in one compressed NumPy file (`numpy.load` reads
        it); written to a temporary name first, so a failed write leaves nothing behind."""
        path = Path(path)
        columns = {
            k: v
            for k, v in vars(self).items()
            if isinstance(v, np.ndarray) and k not in ("horizons", "horizon_times_s")
        }
        tmp = path.with_name(path.name + ".tmp.npz")
        try:
            np.savez_compressed(
                tmp,
                **columns,
                horizons=self.horizons,
                horizon_times_s=self.horizon_times_s,
                end=np.int32(self.end),
                touchdown_t_s=np.float64(self.touchdown_t_s),
                rest_z_map=np.float64(self.rest_z_map),
            )
            tmp.replace(path)
        finally:
            tmp.unlink(missing_ok=True)
        return path


class ClosedLoop:
    """Fly `reference` (the desired trajectory, map frame) in `world` with the full localization
    on `lmap` in the loop. The vehicle starts at rest at the reference's first pose (on the
    floor for a takeoff), the localizer from that known pose within
    ``dronument.eval.experiments.TAKEOFF_SIGMA`` (the C++ default). A reference
    that `check_reference` refuses (through a wall, beyond the limits) raises ValueError before
    anything flies. `wind`: a WindField (its parameters and seed are copied), else still air.
    `stage`: the MPC tracker (default; `tracker` its settings, by default ``tracker_for(limits)``)
    or the desired trajectory handed straight to the controller. A flight ends at the
    reference's end, in a collision, or at a detected touchdown on a landing reference. The
    sensors and the localizer draw from `seed`."""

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
        stage: ReferenceStage = ReferenceStage.MPC,
        tracker: Optional[TrackerSettings] = None,
        safety: Optional[SafetySettings] = SafetySettings(),
        battery: BatterySettings = BatterySettings(),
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
        params.reference_stage = _core.ReferenceStage.__members__[ReferenceStage(stage).label]
        tracker = tracker_for(limits) if tracker is None else tracker
        params.tracker = tracker.native()
        self.tracker = tracker
        params.supervise = safety is not None
        if safety is not None:
            params.safety = safety.native()
        params.battery = battery.native()
        self.reference, self.seed = reference, int(seed)
        self._tags: list[dict[str, Any]] = []
        self._touchdown_time_s = float(params.touchdown_time_s)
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
    def end(self) -> FlightEnd:
        return FlightEnd(int(self._loop.end))

    @property
    def phase(self) -> FlightPhase:
        return FlightPhase(int(self._loop.phase))

    @property
    def reaction(self) -> SafetyAction:
        """The reaction the loop flies (NONE while it flies the desired trajectory)."""
        return SafetyAction(int(self._loop.reaction))

    @property
    def safety_state(self) -> SafetyState:
        return SafetyState(int(self._loop.safety_status.state))

    def safety_causes(self) -> list[str]:
        """The supervisor's active causes, most severe first."""
        return [c.message for c in self._loop.safety_status.causes]

    def command(self, command: Union[OperatorCommand, str]) -> None:
        """The operator's command, handed to the supervisor at the next control period
        (``"land"``, ``OperatorCommand.HOLD``, ...)."""
        if isinstance(command, str):
            names = {c.label: c for c in OperatorCommand}
            if command not in names:
                raise ValueError(f"unknown operator command {command!r}; one of {sorted(names)}")
            command = names[command]
        self._loop.command(_core.OperatorCommand.__members__[OperatorCommand(command).label])

    def set_point(self, p_map: ArrayLike, yaw_rad: Optional[float] = None) -> None:
        """The operator's set-point (map frame; heading kept when None), flown from the next
        control period in manual or semi-autonomous mode (after ``command("takeover")`` or
        ``command("semi_autonomous")``); ignored in the autonomous mode and while a reaction is
        enforced. Semi-autonomous set-points are first cut short of obstacles on the way
        (`flown_set_point`, `set_point_limited`)."""
        p = np.asarray(p_map, np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"set_point: p_map must be 3 finite numbers, got {p_map!r}")
        if yaw_rad is None:
            yaw_rad = float(self.result_tail("yaw_ref_rad"))
        if not math.isfinite(yaw_rad):
            raise ValueError(f"set_point: yaw_rad must be finite, got {yaw_rad}")
        self._loop.set_point(p, float(yaw_rad))

    def result_tail(self, column: str) -> float:
        """The newest record's value of `column` (0 before the first record)."""
        n = int(self._loop.record_count)
        if n == 0:
            return 0.0
        return float(np.asarray(self._loop.records(n - 1)[column])[-1])

    @property
    def flown_set_point(self) -> FloatArray:
        """The last set-point flown (map frame; NaN before any)."""
        return np.asarray(self._loop.flown_set_point)

    @property
    def landing_spot_map(self) -> FloatArray:
        """Where the supervisor's landing goes down (map frame; NaN before one): under the
        vehicle when the map knows the column there to be clear for the guard, else the nearest
        clear spot within 2 m; a failsafe landing's is where it began."""
        return np.asarray(self._loop.landing_spot_map)

    @property
    def landing_replans(self) -> int:
        """How often a controlled landing was laid out again, over a spot checked again, once
        its estimate was trusted again after a doubt (see `landing_holds`)."""
        return int(self._loop.landing_replans)

    @property
    def landing_holds(self) -> int:
        """How often a controlled landing stopped its descent and held level without position
        feedback because its estimate was in doubt: the fused state diverged, or within 0.5 s of
        a jump of 0.3 m beyond its velocity (a reset of the localizer, a false fix)."""
        return int(self._loop.landing_holds)

    @property
    def set_point_limited(self) -> bool:
        """Whether the semi-autonomous filter cut the last set-point short."""
        return bool(self._loop.set_point_limited)

    def tag(self, label: str, **data: Any) -> dict[str, Any]:
        """Tag this moment with the estimated pose in the map (what a manual flight records
        for the restorer: a crack, a photo taken); the tags come with the result."""
        if not isinstance(label, str) or not label:
            raise ValueError("tag: label must be a non-empty string")
        entry = {
            "t_s": self.t_s,
            "label": label,
            "p_est_map": self.p_est_map.tolist(),
            "yaw_est_rad": self.result_tail("yaw_est_rad"),
            **data,
        }
        self._tags.append(entry)
        return entry

    def operator_link(self, up: bool) -> None:
        """Cut (False) or restore the operator link's heartbeats."""
        self._loop.set_operator_link(bool(up))

    def inject(
        self,
        kind: Union["FaultKind", str],
        onset_s: float,
        duration_s: float = math.inf,
        size: float = 0.0,
        stream: Union["SensorStream", str, None] = None,
        direction: ArrayLike = (1.0, 0.0, 0.0),
        rotor: int = 0,
    ) -> None:
        """Schedule a fault over [onset_s, onset_s + duration_s) on the loop's clock; see
        `FaultKind` for what `size` means per kind. Stream faults name their `stream`; drift,
        jump and runaway their `direction` (map frame); a motor loss its `rotor`."""
        kind = FaultKind.parse(kind)
        drill = _core.FaultDrill()
        drill.kind = _core.FaultKind.__members__[kind.label]
        drill.onset_s, drill.duration_s, drill.size = float(onset_s), float(duration_s), float(size)
        if kind in STREAM_FAULTS:
            if stream is None:
                raise ValueError(
                    f"fault {kind.label} needs a stream: one of {SensorStream.labels()}"
                )
            drill.stream = _core.SensorStream.__members__[SensorStream.parse(stream).label]
        d = np.asarray(direction, np.float64)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            raise ValueError(f"fault direction must be 3 finite numbers, got {direction!r}")
        drill.direction = d
        drill.rotor = int(rotor)
        self._loop.add_fault(drill)

    def cut_streams(self, from_s: float, to_s: float, **streams: bool) -> None:
        """Withhold sensor messages over [from_s, to_s): ``lidar``, ``imu``, ``range_down``,
        ``range_up``, ``depth`` (True for each cut)."""
        unknown = set(streams) - set(SensorStream.labels())
        if unknown:
            raise ValueError(f"unknown streams {sorted(unknown)}; one of {SensorStream.labels()}")
        if not from_s <= to_s:
            raise ValueError(f"cut_streams: from_s {from_s} after to_s {to_s}")
        for name, cut in streams.items():
            if cut and to_s > from_s:
                self.inject(FaultKind.STREAM_LOSS, from_s, to_s - from_s, stream=name)

    def corrupt_estimate(
        self, from_s: float, to_s: float, offset_m: ArrayLike = (0.0, 0.0, 0.0), nan: bool = False
    ) -> None:
        """Offset (or make NaN) the estimate the controllers and the supervisor read over
        [from_s, to_s): a localization fault."""
        offset = np.asarray(offset_m, np.float64).reshape(3)
        if not from_s <= to_s:
            raise ValueError(f"corrupt_estimate: from_s {from_s} after to_s {to_s}")
        if to_s == from_s:
            return
        if np.linalg.norm(offset) > 0:
            size = float(np.linalg.norm(offset))
            self.inject(FaultKind.ESTIMATE_JUMP, from_s, to_s - from_s, size, direction=offset)
        if nan:
            self.inject(FaultKind.ESTIMATE_NAN, from_s, to_s - from_s)

    @property
    def ended(self) -> bool:
        """A collision or a touchdown has ended the flight: step() does nothing more."""
        return self.end != FlightEnd.FLYING

    @property
    def p_est_map(self) -> FloatArray:
        """The estimate the controllers read next (map frame)."""
        return np.asarray(self._loop.p_est_map)

    def step(self) -> bool:
        """One dynamics step (2 ms); False once a collision or touchdown has ended the flight."""
        return bool(self._loop.step())

    def run(
        self,
        until_s: Optional[float] = None,
        callback: Optional[Callable[["ClosedLoop"], Any]] = None,
        callback_rate_hz: float = 10.0,
    ) -> ClosedLoopResult:
        """Fly until `until_s` (default: the reference's end, or a resumed mission's, plus
        `landing_wait_s` when the reference ends on the floor) or until the flight ends;
        `callback(self)` every 1 / `callback_rate_hz` s of flight (a script's hook: plots,
        progress, commands)."""
        # A resumed mission runs later than planned; a reaction's hold has no end.
        resumed = float(self._loop.desired_t_end_s)
        planned = resumed if self.t_end_s < resumed < self.t_end_s + 3600.0 else self.t_end_s
        t_end = planned + self.landing_wait_s() if until_s is None else float(until_s)
        if not math.isfinite(t_end):
            raise ValueError(f"until_s must be finite, got {until_s}")
        if callback is None:
            self._loop.run_until(t_end)
        else:
            if not callback_rate_hz > 0:
                raise ValueError(f"callback_rate_hz must be positive, got {callback_rate_hz}")
            period = 1.0 / callback_rate_hz
            while self.t_s < t_end - 1e-9 and not self.ended:
                self._loop.run_until(min(self.t_s + period, t_end))
                callback(self)
        return self.result()

    def landing_wait_s(self) -> float:
        """Time flown past a reference that ends on (or pressing into) the floor, for the
        touchdown to be detected: the detection time and 2 s more; 0 for one ending aloft."""
        if self.reference.p_world[-1, 2] > self.rest_z_map + 1e-6:
            return 0.0
        return self._touchdown_time_s + 2.0

    def result(self) -> ClosedLoopResult:
        """The records so far."""
        c = self._loop.records()
        rotors = self._loop.rotor_count
        c["rotor_speed_cmd_rad_s"] = c["rotor_speed_cmd_rad_s"][:, :rotors]
        c["rotor_speed_rad_s"] = c["rotor_speed_rad_s"][:, :rotors]
        c["tracker_status"] = c["tracker_status"].astype(np.int32)
        return ClosedLoopResult(
            **c,
            horizons=np.asarray(self._loop.horizons()),
            horizon_times_s=np.asarray(self._loop.horizon_times_s, np.float64),
            collision=self._loop.collision,
            end=self.end,
            touchdown_t_s=float(self._loop.touchdown_t_s),
            rest_z_map=self.rest_z_map,
            tags=list(self._tags),
        )
