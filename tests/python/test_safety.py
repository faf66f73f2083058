# SPDX-License-Identifier: BSD-3-Clause
"""The safety supervisor and the battery model through the bindings: the rules on synthetic
time, the operator, the state graph, and bad input refused with a message naming it."""

from __future__ import annotations

import math
from dataclasses import asdict, fields, replace

import pytest
from dronument import _core
from dronument.core.settings import native_fields
from dronument.safety import (
    Battery,
    BatterySettings,
    ClearCondition,
    CommandResult,
    FlightMode,
    MclHealth,
    OperatorCommand,
    SafetyAction,
    SafetyCheck,
    SafetyInputs,
    SafetySettings,
    SafetyState,
    SafetySupervisor,
    StreamInput,
    clear_condition,
    draw_transition_graph,
    transition_graph,
    transitions,
    write_transition_graph,
)
from dronument.safety.settings import STREAMS

DT = 0.01


class Flight:
    """A synthetic flight on a 10 ms grid: every stream, the estimate and the operator link are
    stamped at each step until silenced; faults by overrides."""

    def __init__(self, settings: SafetySettings = SafetySettings()):
        self.supervisor = SafetySupervisor(settings)
        self.inputs = SafetyInputs()
        self.k = 0
        self.silent: dict[str, float] = {}  # "estimate", "link" or a stream: its last stamp

    def silence(self, what: str) -> float:
        self.silent[what] = (self.k - 1) * DT
        return self.silent[what]

    def step(self, **once):
        t_s = self.k * DT
        inputs = self.inputs.stamped(t_s, *[s for s in STREAMS if s not in self.silent])
        held = {}
        for what, last_s in self.silent.items():
            if what == "estimate":
                held["estimate_time_s"] = last_s
            elif what == "link":
                held["operator_heartbeat_s"] = last_s
            else:
                held[what] = replace(getattr(inputs, what), last_message_s=last_s)
        status = self.supervisor.step(t_s, replace(inputs, **held, **once))
        self.k += 1
        return status

    def run(self, seconds: float):
        for _ in range(round(seconds / DT) - 1):
            self.step()
        return self.step()

    def set(self, **values):
        self.inputs = replace(self.inputs, **values)


def test_healthy_flight_raises_nothing():
    f = Flight()
    status = f.run(5.0)
    assert status.action == SafetyAction.NONE
    assert status.state == SafetyState.NOMINAL
    assert status.mode == FlightMode.AUTONOMOUS
    assert status.causes == ()


def test_position_error_thresholds_and_escalation_spacing():
    f = Flight()
    f.set(position_error_m=0.76)
    assert f.step().action == SafetyAction.WARN
    f.set(position_error_m=1.51)
    landed = f.step()
    assert landed.action == SafetyAction.LAND and landed.state == SafetyState.LANDING
    assert landed.has(SafetyCheck.POSITION_ERROR)
    assert "position error" in landed.causes[0].message
    f.set(position_error_m=2.6)
    waiting = f.run(1.0)
    assert waiting.action == SafetyAction.LAND and waiting.escalation_pending
    assert waiting.demanded == SafetyAction.FAILSAFE_LAND
    assert f.run(1.0).action == SafetyAction.FAILSAFE_LAND  # 2 s after the landing began


def test_missing_estimate_is_a_failsafe_landing_within_one_cycle():
    f = Flight()
    f.run(1.0)
    f.silence("estimate")
    for _ in range(10):  # ages 0.01 ... 0.10 s pass
        assert f.step().action == SafetyAction.NONE
    status = f.step()  # 0.11 s
    assert status.action == SafetyAction.FAILSAFE_LAND
    assert status.has(SafetyCheck.ESTIMATE_MISSING)


def test_tilt_error_disarms_after_half_a_second_and_disarm_is_final():
    f = Flight()
    f.set(tilt_error_rad=math.radians(21))
    for _ in range(50):
        assert f.step().action == SafetyAction.NONE
    assert f.step().action == SafetyAction.DISARM
    f.set(tilt_error_rad=0.0)
    refused = f.step(command=OperatorCommand.TAKEOVER)
    assert refused.command_result == CommandResult.REFUSED
    assert "final" in refused.command_message
    assert f.run(5.0).state == SafetyState.DISARMED


def test_muted_after_a_controller_switch():
    f = Flight()
    f.set(position_error_m=2.0)
    assert f.step(controller_switched=True).muted
    assert f.run(0.99).action == SafetyAction.NONE  # up to 0.99 s after it
    assert f.step().action == SafetyAction.LAND  # 1 s after the switch


def test_operator_orders_takeover_and_resume():
    f = Flight()
    f.run(0.5)
    ordered = f.step(command=OperatorCommand.RETURN_TO_TAKEOFF)
    assert ordered.action == SafetyAction.RETURN_TO_TAKEOFF
    assert ordered.has(SafetyCheck.OPERATOR_COMMAND)
    taken = f.step(command=OperatorCommand.TAKEOVER)
    assert taken.command_result == CommandResult.ACCEPTED
    assert taken.state == SafetyState.OPERATOR_CONTROL and taken.mode == FlightMode.MANUAL
    f.set(position_error_m=2.0)
    assert f.run(1.0).action == SafetyAction.WARN  # capped in manual mode
    refused = f.step(command=OperatorCommand.AUTONOMOUS)
    assert refused.command_result == CommandResult.REFUSED and "land" in refused.command_message
    f.set(position_error_m=0.0)
    resumed = f.step(command=OperatorCommand.SEMI_AUTONOMOUS)
    assert resumed.command_result == CommandResult.ACCEPTED
    assert resumed.mode == FlightMode.SEMI_AUTONOMOUS and resumed.state == SafetyState.NOMINAL


def test_escalation_pressed_twice_within_two_seconds():
    f = Flight()
    assert f.step(command=OperatorCommand.ESCALATE).action == SafetyAction.HOLD
    again = f.step(command=OperatorCommand.ESCALATE)
    assert again.command_result == CommandResult.REFUSED and again.action == SafetyAction.HOLD
    f.run(2.0)
    assert f.step(command=OperatorCommand.ESCALATE).action == SafetyAction.LAND


def test_link_loss_holds_then_returns():
    f = Flight()
    f.run(1.0)
    f.silence("link")
    assert f.run(1.0).action == SafetyAction.NONE
    assert f.step().action == SafetyAction.HOLD
    assert f.run(4.99).action == SafetyAction.HOLD
    returning = f.step()
    assert returning.action == SafetyAction.RETURN_TO_TAKEOFF
    assert returning.has(SafetyCheck.OPERATOR_LINK)


def test_sensors_mcl_battery_and_obstacles():
    f = Flight()
    f.set(depth=StreamInput(frozen=True))
    assert f.step().action == SafetyAction.HOLD
    blackout = Flight()
    blackout.set(depth=StreamInput(blank=True))
    assert blackout.step().has(SafetyCheck.SENSOR_BLANK)
    g = Flight()
    g.set(mcl=MclHealth.AMBIGUOUS)
    assert g.step().has(SafetyCheck.MCL_AMBIGUOUS)
    d = Flight(SafetySettings(diverged_s=1.0, diverged_action="land"))
    d.set(estimate_diverged=True)
    warned = d.step()
    assert warned.action == SafetyAction.WARN and warned.has(SafetyCheck.ESTIMATE_DIVERGED)
    assert d.run(0.99).action == SafetyAction.WARN  # t = 0.99 s
    assert d.step().action == SafetyAction.LAND  # t = 1 s: diverged_s
    h = Flight()
    h.set(height_above_ground_m=4.0, distance_to_takeoff_m=20.0)
    h.set(battery=replace(h.inputs.battery, remaining_time_s=57.0))
    status = h.step()
    assert status.action == SafetyAction.RETURN_TO_TAKEOFF
    assert status.time_to_return_s == pytest.approx(28.0)
    o = Flight()
    o.set(obstacle_distance_m=1.0, stopping_distance_m=0.8)  # bumper 0.3 m + 0.8 m
    assert o.step().action == SafetyAction.HOLD


def test_the_battery_model_feeds_the_sag_check():
    battery = Battery()
    healthy = battery.step(900.0, DT)
    assert healthy.voltage_v == pytest.approx(healthy.expected_voltage_v)
    assert healthy.state_of_charge < 1.0 and 900 < healthy.remaining_time_s / 1.0 < 1200
    battery.set_fault_resistance_ohm(0.05)
    sagging = battery.step(900.0, DT)
    assert sagging.expected_voltage_v - sagging.voltage_v == pytest.approx(0.05 * sagging.current_a)
    f = Flight()
    f.set(battery=sagging)
    assert f.step().has(SafetyCheck.BATTERY_SAG)


def test_battery_energy_is_conserved():
    battery = Battery(BatterySettings(capacity_wh=10.0))
    t_s = 0.0
    while not battery.status.empty:
        battery.step(500.0, 0.1)
        t_s += 0.1
    s = battery.status
    assert s.energy_drawn_wh + s.energy_lost_wh == pytest.approx(10.0, rel=2e-3)
    assert s.energy_drawn_wh == pytest.approx(500.0 * t_s / 3600.0, rel=2e-3)


def test_transition_table_and_graph(tmp_path):
    table = transitions()
    assert all(t.from_state != SafetyState.DISARMED for t in table)
    assert {t.from_state for t in table} == set(SafetyState) - {SafetyState.DISARMED}
    dot = transition_graph()
    assert dot.startswith("digraph safety {")
    assert all(f'"{s.label}"' in dot for s in SafetyState)
    assert dot.count("->") == len(table)
    assert write_transition_graph(tmp_path / "safety.dot").read_text() == dot
    import matplotlib.pyplot as plt

    fig = draw_transition_graph()
    assert fig.axes
    plt.close(fig)
    assert clear_condition(SafetyAction.WARN) == ClearCondition.CAUSE_CLEARS
    assert clear_condition(SafetyAction.LAND) == ClearCondition.OPERATOR
    assert clear_condition(SafetyAction.DISARM) == ClearCondition.NEVER


def test_settings_reach_the_supervisor():
    s = SafetySettings.from_dict({"lidar": {"timeout_s": 0.5}, "geofence_action": "hold"})
    assert s.lidar.timeout_s == 0.5
    assert s.lidar.min_rate_hz == SafetySettings().lidar.min_rate_hz  # the stream's own default
    assert s.lidar.loss_action == "land"
    native = s.native()
    assert native.geofence_action == _core.SafetyAction.hold
    assert native.lidar.timeout_s == 0.5
    assert SafetySupervisor(s).settings == s


def test_inputs_mirror_the_cpp_struct():
    ours = {f.name for f in fields(SafetyInputs)}
    assert ours == set(native_fields(_core.SafetyInputs()))
    native = native_fields(SafetyInputs().native())
    theirs = native_fields(_core.SafetyInputs())
    assert native == theirs  # the defaults agree
    plain = asdict(SafetyInputs())
    assert set(plain["battery"]) == set(native_fields(_core.BatteryStatus()))


@pytest.mark.parametrize(
    ("values", "match"),
    [
        ({"position_error_land_m": -1.0}, "position_error_land_m"),
        ({"position_error_failsafe_m": 1.0}, "position_error_land_m must not exceed"),
        ({"estimate_timeout_s": float("nan")}, "estimate_timeout_s"),
        ({"throttle_land": 1.5}, "throttle_land"),
        ({"min_height_m": 3.0, "max_height_m": 2.0}, "min_height_m"),
    ],
)
def test_bad_settings_raise_value_error_naming_the_field(values, match):
    with pytest.raises(ValueError, match=match):
        SafetySupervisor(SafetySettings(**values))


def test_bad_input_raises_value_error():
    with pytest.raises(ValueError, match=r"unknown value 'crash'.*geofence_action"):
        SafetySettings(geofence_action="crash").native()
    with pytest.raises(ValueError, match=r"unknown setting\(s\) \['nope'\] in 'safety.lidar'"):
        SafetySettings.from_dict({"lidar": {"nope": 1}})
    with pytest.raises(ValueError, match=r"unknown setting\(s\) \['fast'\] in 'safety'"):
        SafetySettings.from_dict({"fast": True})
    with pytest.raises(ValueError, match="lidar.timeout_s"):
        SafetySupervisor(SafetySettings.from_dict({"lidar": {"timeout_s": 0.0}}))
    supervisor = SafetySupervisor()
    supervisor.step(1.0, SafetyInputs())
    with pytest.raises(ValueError, match="t_s must not go back"):
        supervisor.step(0.5, SafetyInputs())
    with pytest.raises(ValueError, match="t_s must be a finite"):
        supervisor.step(float("nan"), SafetyInputs())
    with pytest.raises(ValueError, match="unknown stream"):
        SafetyInputs().stamped(0.0, "sonar")
    with pytest.raises(ValueError, match="power_w"):
        Battery().step(-5.0, 0.01)
    with pytest.raises(ValueError, match="dt_s"):
        Battery().step(5.0, 0.0)
    with pytest.raises(ValueError, match="capacity_wh"):
        Battery(BatterySettings(capacity_wh=0.0))
    with pytest.raises(ValueError, match="ocv_soc"):
        Battery(BatterySettings(ocv_soc=(0.0, 1.0)))
    with pytest.raises(ValueError, match="MclHealth"):
        SafetyInputs(mcl=7).native()  # type: ignore[arg-type]


def test_a_silent_lidar_lands_and_an_absent_stream_is_not_checked():
    f = Flight()
    f.run(1.0)
    f.silence("lidar")
    assert f.run(0.3).action == SafetyAction.NONE  # 0.30 s without a scan passes
    status = f.step()
    assert status.action == SafetyAction.LAND
    assert status.has(SafetyCheck.SENSOR_TIMEOUT) and "lidar" in status.causes[0].message
    g = Flight()
    g.set(range_up=StreamInput(present=False, frozen=True))
    assert g.run(1.0).action == SafetyAction.NONE
