// SPDX-License-Identifier: BSD-3-Clause
#include "common.hpp"
#include "dronument/safety/battery.hpp"
#include "dronument/safety/safety_supervisor.hpp"

namespace dronument::bindings {

namespace {

void define_safety_enums(py::module_& m) {
  py::enum_<SafetyAction>(m, "SafetyAction")
      .value("none", SafetyAction::kNone)
      .value("warn", SafetyAction::kWarn)
      .value("hold", SafetyAction::kHold)
      .value("terminate_trajectory", SafetyAction::kTerminateTrajectory)
      .value("return_to_takeoff", SafetyAction::kReturnToTakeoff)
      .value("land", SafetyAction::kLand)
      .value("failsafe_land", SafetyAction::kFailsafeLand)
      .value("disarm", SafetyAction::kDisarm);
  py::enum_<FlightMode>(m, "FlightMode")
      .value("manual", FlightMode::kManual)
      .value("semi_autonomous", FlightMode::kSemiAutonomous)
      .value("autonomous", FlightMode::kAutonomous);
  py::enum_<SafetyState> state(m, "SafetyState");
  for (int i = 0; i <= static_cast<int>(SafetyState::kDisarmed); ++i) {
    state.value(name(static_cast<SafetyState>(i)), static_cast<SafetyState>(i));
  }
  py::enum_<SafetyCheck> check(m, "SafetyCheck");
  for (int i = 0; i <= static_cast<int>(kLastSafetyCheck); ++i) {
    check.value(name(static_cast<SafetyCheck>(i)), static_cast<SafetyCheck>(i));
  }
  py::enum_<OperatorCommand> command(m, "OperatorCommand");
  for (int i = 0; i <= static_cast<int>(OperatorCommand::kEscalate); ++i) {
    command.value(name(static_cast<OperatorCommand>(i)), static_cast<OperatorCommand>(i));
  }
  py::enum_<MclHealth>(m, "MclHealth")
      .value("ok", MclHealth::kOk)
      .value("ambiguous", MclHealth::kAmbiguous)
      .value("lost", MclHealth::kLost);
  py::enum_<CommandResult>(m, "CommandResult")
      .value("none", CommandResult::kNone)
      .value("accepted", CommandResult::kAccepted)
      .value("refused", CommandResult::kRefused);
  py::enum_<ClearCondition>(m, "ClearCondition")
      .value("cause_clears", ClearCondition::kCauseClears)
      .value("operator", ClearCondition::kOperator)
      .value("never", ClearCondition::kNever);
}

void define_safety_params(py::module_& m) {
  py::class_<StreamCheck>(m, "StreamCheck")
      .def(py::init<>())
      .def_readwrite("timeout_s", &StreamCheck::timeout_s)
      .def_readwrite("min_rate_hz", &StreamCheck::min_rate_hz)
      .def_readwrite("loss_action", &StreamCheck::loss_action)
      .def_readwrite("rate_action", &StreamCheck::rate_action);
  using P = SafetyParams;
  py::class_<P>(m, "SafetyParams")
      .def(py::init<>())
      .def_readwrite("lidar", &P::lidar)
      .def_readwrite("imu", &P::imu)
      .def_readwrite("range_down", &P::range_down)
      .def_readwrite("range_up", &P::range_up)
      .def_readwrite("depth", &P::depth)
      .def_readwrite("estimate_timeout_s", &P::estimate_timeout_s)
      .def_readwrite("mcl_lost_s", &P::mcl_lost_s)
      .def_readwrite("mcl_lost_action", &P::mcl_lost_action)
      .def_readwrite("diverged_s", &P::diverged_s)
      .def_readwrite("diverged_action", &P::diverged_action)
      .def_readwrite("icp_rejected_warn", &P::icp_rejected_warn)
      .def_readwrite("icp_rejected_land", &P::icp_rejected_land)
      .def_readwrite("innovation_land_m", &P::innovation_land_m)
      .def_readwrite("innovation_heading_land_rad", &P::innovation_heading_land_rad)
      .def_readwrite("covariance_warn_m2", &P::covariance_warn_m2)
      .def_readwrite("covariance_land_m2", &P::covariance_land_m2)
      .def_readwrite("disagreement_warn_m", &P::disagreement_warn_m)
      .def_readwrite("disagreement_land_m", &P::disagreement_land_m)
      .def_readwrite("position_error_warn_m", &P::position_error_warn_m)
      .def_readwrite("position_error_land_m", &P::position_error_land_m)
      .def_readwrite("position_error_failsafe_m", &P::position_error_failsafe_m)
      .def_readwrite("tilt_land_rad", &P::tilt_land_rad)
      .def_readwrite("tilt_error_disarm_rad", &P::tilt_error_disarm_rad)
      .def_readwrite("tilt_error_disarm_s", &P::tilt_error_disarm_s)
      .def_readwrite("heading_error_warn_rad", &P::heading_error_warn_rad)
      .def_readwrite("heading_error_land_rad", &P::heading_error_land_rad)
      .def_readwrite("throttle_land", &P::throttle_land)
      .def_readwrite("throttle_land_s", &P::throttle_land_s)
      .def_readwrite("mute_after_switch_s", &P::mute_after_switch_s)
      .def_readwrite("battery_low_soc", &P::battery_low_soc)
      .def_readwrite("battery_critical_soc", &P::battery_critical_soc)
      .def_readwrite("battery_sag_v", &P::battery_sag_v)
      .def_readwrite("battery_sag_action", &P::battery_sag_action)
      .def_readwrite("land_speed_mps", &P::land_speed_mps)
      .def_readwrite("return_speed_mps", &P::return_speed_mps)
      .def_readwrite("battery_reserve_s", &P::battery_reserve_s)
      .def_readwrite("min_height_m", &P::min_height_m)
      .def_readwrite("max_height_m", &P::max_height_m)
      .def_readwrite("geofence_action", &P::geofence_action)
      .def_readwrite("obstacle_margin_m", &P::obstacle_margin_m)
      .def_readwrite("obstacle_action", &P::obstacle_action)
      .def_readwrite("disagreement_action", &P::disagreement_action)
      .def_readwrite("operator_link_required", &P::operator_link_required)
      .def_readwrite("link_loss_s", &P::link_loss_s)
      .def_readwrite("link_loss_hold_s", &P::link_loss_hold_s)
      .def_readwrite("link_loss_action", &P::link_loss_action)
      .def_readwrite("escalation_spacing_s", &P::escalation_spacing_s)
      .def_readwrite("initial_mode", &P::initial_mode);
  py::class_<BatteryParams>(m, "BatteryParams")
      .def(py::init<>())
      .def_readwrite("capacity_wh", &BatteryParams::capacity_wh)
      .def_readwrite("cells", &BatteryParams::cells)
      .def_readwrite("internal_resistance_ohm", &BatteryParams::internal_resistance_ohm)
      .def_readwrite("ocv_soc", &BatteryParams::ocv_soc)
      .def_readwrite("ocv_cell_v", &BatteryParams::ocv_cell_v)
      .def_readwrite("initial_soc", &BatteryParams::initial_soc);
}

void define_battery(py::module_& m) {
  using B = BatteryStatus;
  py::class_<B>(m, "BatteryStatus")
      .def(py::init<>())
      .def_readwrite("state_of_charge", &B::state_of_charge)
      .def_readwrite("open_circuit_v", &B::open_circuit_v)
      .def_readwrite("voltage_v", &B::voltage_v)
      .def_readwrite("expected_voltage_v", &B::expected_voltage_v)
      .def_readwrite("current_a", &B::current_a)
      .def_readwrite("power_w", &B::power_w)
      .def_readwrite("energy_drawn_wh", &B::energy_drawn_wh)
      .def_readwrite("energy_lost_wh", &B::energy_lost_wh)
      .def_readwrite("remaining_time_s", &B::remaining_time_s)
      .def_readwrite("power_limited", &B::power_limited)
      .def_readwrite("empty", &B::empty);
  py::class_<Battery>(m, "Battery")
      .def(py::init<const BatteryParams&>(), py::arg("params") = BatteryParams{})
      .def_property_readonly("params", &Battery::params)
      .def("step", &Battery::step, py::arg("power_w"), py::arg("dt_s"))
      .def_property_readonly("status", &Battery::status)
      .def("set_fault_resistance_ohm", &Battery::set_fault_resistance_ohm,
           py::arg("resistance_ohm"))
      .def_property_readonly("fault_resistance_ohm", &Battery::fault_resistance_ohm)
      .def("open_circuit_v", &Battery::open_circuit_v, py::arg("soc"));
}

void define_safety_inputs(py::module_& m) {
  py::class_<StreamInput>(m, "StreamInput")
      .def(py::init<>())
      .def_readwrite("present", &StreamInput::present)
      .def_readwrite("last_message_s", &StreamInput::last_message_s)
      .def_readwrite("frozen", &StreamInput::frozen)
      .def_readwrite("blank", &StreamInput::blank)
      .def_readwrite("rate_hz", &StreamInput::rate_hz);
  using I = SafetyInputs;
  py::class_<I>(m, "SafetyInputs")
      .def(py::init<>())
      .def_readwrite("lidar", &I::lidar)
      .def_readwrite("imu", &I::imu)
      .def_readwrite("range_down", &I::range_down)
      .def_readwrite("range_up", &I::range_up)
      .def_readwrite("depth", &I::depth)
      .def_readwrite("estimate_time_s", &I::estimate_time_s)
      .def_readwrite("estimate_valid", &I::estimate_valid)
      .def_readwrite("mcl", &I::mcl)
      .def_readwrite("estimate_diverged", &I::estimate_diverged)
      .def_readwrite("icp_rejected_run", &I::icp_rejected_run)
      .def_readwrite("innovation_m", &I::innovation_m)
      .def_readwrite("innovation_heading_rad", &I::innovation_heading_rad)
      .def_readwrite("position_cov_trace_m2", &I::position_cov_trace_m2)
      .def_readwrite("mcl_fused_disagreement_m", &I::mcl_fused_disagreement_m)
      .def_readwrite("airborne", &I::airborne)
      .def_readwrite("controller_switched", &I::controller_switched)
      .def_readwrite("touchdown", &I::touchdown)
      .def_readwrite("position_error_m", &I::position_error_m)
      .def_readwrite("tilt_rad", &I::tilt_rad)
      .def_readwrite("tilt_error_rad", &I::tilt_error_rad)
      .def_readwrite("heading_error_rad", &I::heading_error_rad)
      .def_readwrite("throttle", &I::throttle)
      .def_readwrite("battery_present", &I::battery_present)
      .def_readwrite("battery", &I::battery)
      .def_readwrite("height_above_ground_m", &I::height_above_ground_m)
      .def_readwrite("distance_to_takeoff_m", &I::distance_to_takeoff_m)
      .def_readwrite("inside_safety_area", &I::inside_safety_area)
      .def_readwrite("z_world_m", &I::z_world_m)
      .def_readwrite("obstacle_distance_m", &I::obstacle_distance_m)
      .def_readwrite("stopping_distance_m", &I::stopping_distance_m)
      .def_readwrite("command", &I::command)
      .def_readwrite("operator_heartbeat_s", &I::operator_heartbeat_s);
}

void define_safety_outputs(py::module_& m) {
  py::class_<SafetyCause>(m, "SafetyCause")
      .def_readonly("check", &SafetyCause::check)
      .def_readonly("action", &SafetyCause::action)
      .def_readonly("message", &SafetyCause::message);
  using S = SafetyStatus;
  py::class_<S>(m, "SafetyStatus")
      .def_readonly("t_s", &S::t_s)
      .def_readonly("action", &S::action)
      .def_readonly("mode", &S::mode)
      .def_readonly("state", &S::state)
      .def_readonly("causes", &S::causes)
      .def_readonly("demanded", &S::demanded)
      .def_readonly("escalation_pending", &S::escalation_pending)
      .def_readonly("muted", &S::muted)
      .def_readonly("command_result", &S::command_result)
      .def_readonly("command_message", &S::command_message)
      .def_readonly("time_to_land_s", &S::time_to_land_s)
      .def_readonly("time_to_return_s", &S::time_to_return_s);
  py::class_<SafetyTransition>(m, "SafetyTransition")
      .def_readonly("from_state", &SafetyTransition::from)
      .def_readonly("to_state", &SafetyTransition::to)
      .def_readonly("trigger", &SafetyTransition::trigger);
}

}  // namespace

void define_safety(py::module_& m) {
  define_safety_enums(m);
  define_safety_params(m);
  define_battery(m);
  define_safety_inputs(m);
  define_safety_outputs(m);
  py::class_<SafetySupervisor>(m, "SafetySupervisor")
      .def(py::init<const SafetyParams&>(), py::arg("params") = SafetyParams{})
      .def_property_readonly("params", &SafetySupervisor::params)
      .def("step", &SafetySupervisor::step, py::arg("t_s"), py::arg("inputs"))
      .def_property_readonly("status", &SafetySupervisor::status)
      .def_property_readonly("state", &SafetySupervisor::state);
  m.def("safety_transitions", &safety_transitions);
  m.def("safety_transitions_dot", &safety_transitions_dot);
  m.def("clear_condition", &clear_condition, py::arg("action"));
}

}  // namespace dronument::bindings
