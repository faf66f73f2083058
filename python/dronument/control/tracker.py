# SPDX-License-Identifier: BSD-3-Clause
"""The MPC tracker of mrs_uav_trackers' kind, in C++: per axis (x, y, z of the world frame, z up,
and heading) a chain of four integrators with snap as input, a 40-step horizon (one control
period, then 0.2 s steps), box limits on velocity, acceleration, jerk and snap, and a dual
active-set QP solver warm-started from the last active set. When the boxes cannot all be met at
the horizon samples, the axis' QP is solved soft (status ``SOFTENED``).

Arrays: desired samples are N x 4 (one row per horizon step, columns x, y, z, heading); the
reference and the state are 4 x 4 (row = axis, column = position, velocity, acceleration, jerk).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from dronument import _core
from dronument.core.arrays import FloatArray
from dronument.core.enums import LabelledEnum
from dronument.core.settings import build_settings, to_native


class QpStatus(LabelledEnum):
    """One axis' QP: every box met, softened (the least excess flown), the iteration cap hit, or
    infeasible (a hard QP's report)."""

    SOLVED = 0
    SOFTENED = 1
    MAX_ITERATIONS = 2
    INFEASIBLE = 3


@dataclass(frozen=True)
class AxisLimits:
    """Symmetric bounds of one axis group: m/s, m/s^2, m/s^3, m/s^4 (heading: rad/s, ...)."""

    speed: float = 1.0
    acceleration: float = 1.0
    jerk: float = 20.0
    snap: float = 20.0


@dataclass(frozen=True)
class TrackerSettings:
    """Mirror of the C++ ``TrackerParams``: the anchor's horizon and weights, the control
    manager's default limits; z upward by ``ascending``, downward by ``descending``."""

    control_period_s: float = 0.01
    horizon_steps: int = 40
    horizon_step_s: float = 0.2
    weight_position: float = 5000.0
    weight_velocity: float = 0.0
    weight_acceleration: float = 150.0
    weight_jerk: float = 150.0
    weight_snap: float = 1.0
    braking_weight_velocity: float = 2000.0
    braking_samples: int = 5
    relaxed_steps: int = 10
    slack_weight_linear: float = 1e6
    slack_weight_quadratic: float = 0.5
    snap_tolerance: float = 0.01
    max_iterations: int = 400
    warm_start: bool = True
    snap_feedforward: bool = True
    horizontal: AxisLimits = field(default_factory=AxisLimits)
    ascending: AxisLimits = field(default_factory=AxisLimits)
    descending: AxisLimits = field(default_factory=AxisLimits)
    heading: AxisLimits = field(default_factory=lambda: AxisLimits(1.0, 1.0, 20.0, 20.0))

    def native(self) -> _core.TrackerParams:
        """The C++ params struct."""
        return to_native(self, _core.TrackerParams())

    @classmethod
    def from_dict(cls, settings: dict[str, Any]) -> "TrackerSettings":
        return build_settings(cls, settings, "tracker")


@dataclass(frozen=True)
class TrackerOutput:
    """One update: the virtual vehicle one control period later (4 x 4, heading wrapped to
    [-pi, pi)), the predicted horizon (N x 16, column 4 axis + derivative), and per axis the QP
    status, dual active-set iterations, solve time (s) and braking mode."""

    t_s: float
    reference: FloatArray
    horizon: FloatArray
    status: tuple[QpStatus, ...]
    iterations: tuple[int, ...]
    solve_time_s: tuple[float, ...]
    braking: tuple[bool, ...]


@dataclass(frozen=True)
class AxisQp:
    """One axis' QP of the last update: min 1/2 u' H u + f' u s.t. lower <= A u <= upper, with the
    tracker's solution and objective; ``softened``: the soft QP over snap and slacks."""

    H: FloatArray
    f: FloatArray
    A: FloatArray
    lower: FloatArray
    upper: FloatArray
    solution: FloatArray
    objective: float
    softened: bool


def _samples(values: ArrayLike | None, steps: int, name: str) -> FloatArray | None:
    if values is None:
        return None
    array = np.asarray(values, dtype=float)
    if array.ndim == 1 and array.shape == (4,):
        array = np.tile(array, (steps, 1))
    if array.shape != (steps, 4):
        raise ValueError(f"{name} must be {steps} x 4 (x, y, z, heading), got {array.shape}")
    return np.ascontiguousarray(array)


class MpcTracker:
    """The reference generator: :meth:`update` once per control period with the desired
    trajectory at :attr:`horizon_times_s` after ``t_s`` (a single (x, y, z, heading) is a
    waypoint held over the horizon)."""

    def __init__(self, settings: TrackerSettings | None = None) -> None:
        self.settings = settings or TrackerSettings()
        self._native = _core.MpcTracker(self.settings.native())

    @property
    def horizon_times_s(self) -> FloatArray:
        return np.asarray(self._native.horizon_times_s)

    @property
    def state(self) -> FloatArray:
        """The virtual vehicle: 4 x 4, row = axis, column = derivative."""
        return np.asarray(self._native.state)

    def reset(self, state: ArrayLike) -> None:
        """Places the virtual vehicle (4 x 4), keeping the solvers' warm starts."""
        array = np.asarray(state, dtype=float)
        if array.shape != (4, 4):
            raise ValueError(f"state must be 4 x 4 (axis x derivative), got {array.shape}")
        self._native.reset(array)

    def update(
        self,
        t_s: float,
        position: ArrayLike,
        velocity: ArrayLike | None = None,
        acceleration: ArrayLike | None = None,
        jerk: ArrayLike | None = None,
    ) -> TrackerOutput:
        steps = self.settings.horizon_steps
        out = self._native.update(
            float(t_s),
            _samples(position, steps, "position"),
            _samples(velocity, steps, "velocity"),
            _samples(acceleration, steps, "acceleration"),
            _samples(jerk, steps, "jerk"),
        )
        return TrackerOutput(
            t_s=out.t_s,
            reference=np.asarray(out.reference),
            horizon=np.asarray(out.horizon),
            status=tuple(QpStatus(int(s)) for s in out.status),
            iterations=tuple(out.iterations),
            solve_time_s=tuple(out.solve_time_s),
            braking=tuple(out.braking),
        )

    def axis_qp(self, axis: int) -> AxisQp:
        """The QP of ``axis`` (0 x, 1 y, 2 z, 3 heading) in the last update, as NumPy arrays."""
        return AxisQp(**self._native.axis_qp(int(axis)))
