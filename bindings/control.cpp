// SPDX-License-Identifier: BSD-3-Clause
#include "common.hpp"
#include "dronument/control/flight_control.hpp"
#include "dronument/control/mixer.hpp"
#include "dronument/control/rate_controller.hpp"
#include "dronument/control/so3_controller.hpp"

namespace dronument::bindings {

namespace {

Eigen::Vector4d wxyz(const Eigen::Quaterniond& q) {
  return {q.w(), q.x(), q.y(), q.z()};
}

void define_control_params(py::module_& m) {
  py::class_<So3ControllerParams>(m, "So3ControllerParams")
      .def(py::init<>())
      .def_readwrite("kp_per_s2", &So3ControllerParams::kp_per_s2)
      .def_readwrite("kv_per_s", &So3ControllerParams::kv_per_s)
      .def_readwrite("kq_per_s", &So3ControllerParams::kq_per_s)
      .def_readwrite("max_tilt_rad", &So3ControllerParams::max_tilt_rad)
      .def_readwrite("throttle_limit", &So3ControllerParams::throttle_limit)
      .def_readwrite("acceleration_feedforward", &So3ControllerParams::acceleration_feedforward)
      .def_readwrite("jerk_feedforward", &So3ControllerParams::jerk_feedforward)
      .def_readwrite("drag_feedforward", &So3ControllerParams::drag_feedforward);
  py::class_<RateControllerParams>(m, "RateControllerParams")
      .def(py::init<>())
      .def_readwrite("kp_per_s", &RateControllerParams::kp_per_s)
      .def_readwrite("ki_per_s2", &RateControllerParams::ki_per_s2)
      .def_readwrite("integral_limit_rad_s2", &RateControllerParams::integral_limit_rad_s2)
      .def_readwrite("kd", &RateControllerParams::kd);
  py::enum_<ControlStatus>(m, "ControlStatus")
      .value("ok", ControlStatus::kOk)
      .value("unreachable_tilt", ControlStatus::kUnreachableTilt)
      .value("invalid_input", ControlStatus::kInvalidInput);
}

void define_control_records(py::module_& m) {
  py::class_<StateEstimate>(m, "StateEstimate")
      .def(py::init<>())
      .def_readwrite("p_world", &StateEstimate::p_world)
      .def_readwrite("v_world", &StateEstimate::v_world)
      .def_property(
          "q_world_body", [](const StateEstimate& s) { return wxyz(s.q_world_body); },
          [](StateEstimate& s, const Eigen::Vector4d& q) {
            s.q_world_body = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
          },
          "attitude as (w, x, y, z)")
      .def_readwrite("omega_body", &StateEstimate::omega_body);
  py::class_<TrackingReference>(m, "TrackingReference")
      .def(py::init<>())
      .def_readwrite("p_world", &TrackingReference::p_world)
      .def_readwrite("v_world", &TrackingReference::v_world)
      .def_readwrite("a_world", &TrackingReference::a_world)
      .def_readwrite("j_world", &TrackingReference::j_world)
      .def_readwrite("heading_rad", &TrackingReference::heading_rad)
      .def_readwrite("heading_rate_rad_s", &TrackingReference::heading_rate_rad_s);
  py::class_<So3Command>(m, "So3Command")
      .def_readonly("thrust_n", &So3Command::thrust_n)
      .def_readonly("omega_body_rad_s", &So3Command::omega_body_rad_s)
      .def_property_readonly("q_world_body_des",
                             [](const So3Command& c) { return wxyz(c.q_world_body_des); })
      .def_readonly("a_thrust_world_mps2", &So3Command::a_thrust_world_mps2)
      .def_readonly("tilt_des_rad", &So3Command::tilt_des_rad)
      .def_readonly("status", &So3Command::status)
      .def_readonly("tilt_limited", &So3Command::tilt_limited)
      .def_readonly("thrust_limited", &So3Command::thrust_limited);
  py::class_<RateCommand>(m, "RateCommand")
      .def_readonly("torque_body_nm", &RateCommand::torque_body_nm)
      .def_readonly("invalid_input", &RateCommand::invalid_input);
  py::class_<MixerOutput>(m, "MixerOutput")
      .def_property_readonly("rotor_speed_cmd_rad_s",
                             [](const MixerOutput& o) { return VecX(o.rotor_speed_cmd_rad_s); })
      .def_property_readonly("rotor_thrust_n",
                             [](const MixerOutput& o) { return VecX(o.rotor_thrust_n); })
      .def_readonly("achieved", &MixerOutput::achieved)
      .def_readonly("roll_pitch_limited", &MixerOutput::roll_pitch_limited)
      .def_readonly("thrust_limited", &MixerOutput::thrust_limited)
      .def_readonly("yaw_limited", &MixerOutput::yaw_limited)
      .def_property_readonly("saturated", &MixerOutput::saturated);
}

}  // namespace

void define_control(py::module_& m) {
  define_control_params(m);
  define_control_records(m);
  py::class_<So3Controller>(m, "So3Controller")
      .def(py::init<const So3ControllerParams&, const MultirotorParams&>(),
           py::arg("params") = So3ControllerParams{}, py::arg("vehicle") = MultirotorParams{})
      .def_property_readonly("params", &So3Controller::params)
      .def_property_readonly("hover_thrust_n", &So3Controller::hover_thrust_n)
      .def_property_readonly("max_thrust_n", &So3Controller::max_thrust_n)
      .def("update", &So3Controller::update, py::arg("estimate"), py::arg("reference"));
  py::class_<RateController>(m, "RateController")
      .def(py::init<const RateControllerParams&, const MultirotorParams&>(),
           py::arg("params") = RateControllerParams{}, py::arg("vehicle") = MultirotorParams{})
      .def_property_readonly("params", &RateController::params)
      .def("update", &RateController::update, py::arg("omega_body_cmd"), py::arg("omega_body_meas"),
           py::arg("dt_s"), py::arg("saturated") = false)
      .def("reset", &RateController::reset)
      .def_property_readonly("integral_rad_s2", &RateController::integral_rad_s2);
  py::class_<Mixer>(m, "Mixer")
      .def(py::init<const MultirotorParams&>(), py::arg("vehicle") = MultirotorParams{})
      .def("mix", py::overload_cast<double, const Vec3&>(&Mixer::mix, py::const_),
           py::arg("thrust_n"), py::arg("torque_body_nm"))
      .def_property_readonly("allocation",
                             [](const Mixer& x) { return Eigen::MatrixXd(x.allocation()); })
      .def_property_readonly("min_rotor_thrust_n", &Mixer::min_rotor_thrust_n)
      .def_property_readonly("max_rotor_thrust_n", &Mixer::max_rotor_thrust_n);
  py::class_<FlightControlOutput>(m, "FlightControlOutput")
      .def_readonly("rotor_speed_cmd_rad_s", &FlightControlOutput::rotor_speed_cmd_rad_s)
      .def_readonly("status", &FlightControlOutput::status)
      .def_readonly("tilt_limited", &FlightControlOutput::tilt_limited)
      .def_readonly("thrust_limited", &FlightControlOutput::thrust_limited)
      .def_readonly("mixer_saturated", &FlightControlOutput::mixer_saturated);
  py::class_<FlightControl>(m, "FlightControl")
      .def(py::init<const So3ControllerParams&, const RateControllerParams&,
                    const MultirotorParams&, int>(),
           py::arg("so3") = So3ControllerParams{}, py::arg("rate") = RateControllerParams{},
           py::arg("vehicle") = MultirotorParams{}, py::arg("control_every") = 5)
      .def("step", &FlightControl::step, py::arg("estimate"), py::arg("reference"), py::arg("dt_s"))
      .def_property_readonly("last_command", &FlightControl::last_command)
      .def("reset", &FlightControl::reset);
  m.def(
      "fly_with_perfect_state",
      [](const MultirotorParams& vehicle, FlightControl& control, const MultirotorState& start,
         const std::vector<TrackingReference>& references, double dt_s, const Vec3& wind) {
        py::gil_scoped_release unlocked;
        return fly_with_perfect_state(vehicle, control, start, references, dt_s, wind);
      },
      py::arg("vehicle"), py::arg("control"), py::arg("start"), py::arg("references"),
      py::arg("dt_s"), py::arg("wind_world_mps") = Vec3::Zero(),
      "Positions (N x 3) of the vehicle flown along one reference per step with its true state "
      "fed back");
}

}  // namespace dronument::bindings
