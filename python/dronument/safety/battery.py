# SPDX-License-Identifier: BSD-3-Clause
"""The battery discharge model, in C++: an open-circuit voltage (per-cell curve against the state
of charge) behind an internal resistance, fed each step with the electrical power the vehicle
draws (the dynamics' ``MultirotorOutputs.electrical_power_w``) and the step's length. A fault adds
resistance the healthy model does not know: the terminal voltage then sags below
``expected_voltage_v``, which the safety supervisor watches."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from dronument import _core
from dronument.safety.settings import BatterySettings


@dataclass(frozen=True)
class BatteryStatus:
    """The pack after a step (mirror of the C++ ``BatteryStatus``)."""

    state_of_charge: float = 1.0  # 0 empty, 1 full, by chemical energy
    open_circuit_v: float = 0.0
    voltage_v: float = 0.0  # at the terminals, under the load
    expected_voltage_v: float = 0.0  # the healthy model's terminal voltage at this current
    current_a: float = 0.0
    power_w: float = 0.0  # delivered at the terminals
    energy_drawn_wh: float = 0.0
    energy_lost_wh: float = 0.0  # dissipated in the internal resistance
    remaining_time_s: float = math.inf  # at the present draw
    power_limited: bool = False  # the pack could not deliver the power asked
    empty: bool = False

    @classmethod
    def from_native(cls, native: _core.BatteryStatus) -> "BatteryStatus":
        return cls(**{f.name: getattr(native, f.name) for f in fields(cls)})


class Battery:
    """A lithium-polymer pack discharged by the power drawn; see :class:`BatterySettings`."""

    def __init__(self, settings: BatterySettings = BatterySettings()):
        self.settings = settings
        self._battery = _core.Battery(settings.native())

    def step(self, power_w: float, dt_s: float) -> BatteryStatus:
        """Draw `power_w` (W, >= 0) for `dt_s` (s, > 0)."""
        return BatteryStatus.from_native(self._battery.step(float(power_w), float(dt_s)))

    @property
    def status(self) -> BatteryStatus:
        return BatteryStatus.from_native(self._battery.status)

    def set_fault_resistance_ohm(self, resistance_ohm: float) -> None:
        """Extra series resistance from a fault (a damaged cell); 0 heals it."""
        self._battery.set_fault_resistance_ohm(float(resistance_ohm))

    @property
    def fault_resistance_ohm(self) -> float:
        return float(self._battery.fault_resistance_ohm)

    def open_circuit_v(self, soc: float) -> float:
        """The pack's open-circuit voltage at a state of charge (clamped to [0, 1])."""
        return float(self._battery.open_circuit_v(float(soc)))
