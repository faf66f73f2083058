// SPDX-License-Identifier: BSD-3-Clause
#include "common.hpp"
#include "dronument/core/check.hpp"
#include "dronument/dynamics/contact.hpp"
#include "dronument/dynamics/multirotor.hpp"
#include "dronument/dynamics/run.hpp"
#include "dronument/dynamics/wind_field.hpp"

namespace dronument::bindings {

namespace {

constexpr double kNoFloor = -std::numeric_limits<double>::infinity();

RotorVector rotors(const VecX& v) {
  require(v.size() <= kMaxRotors, [&] {
    return "at most " + std::to_string(kMaxRotors) + " rotor values, got " +
           std::to_string(v.size());
  });
  return RotorVector(v);
}

Eigen::Vector4d wxyz(const Eigen::Quaterniond& q) {
  return {q.w(), q.x(), q.y(), q.z()};
}

void define_dynamics_params(py::module_& m) {
  py::class_<MultirotorParams>(m, "MultirotorParams")
      .def(py::init<>())
      .def_readwrite("mass_kg", &MultirotorParams::mass_kg)
      .def_readwrite("inertia_body_kg_m2", &MultirotorParams::inertia_body_kg_m2)
      .def_readwrite("rotor_count", &MultirotorParams::rotor_count)
      .def_readwrite("arm_length_m", &MultirotorParams::arm_length_m)
      .def_readwrite("first_rotor_azimuth_rad", &MultirotorParams::first_rotor_azimuth_rad)
      .def_readwrite("rotor_height_m", &MultirotorParams::rotor_height_m)
      .def_readwrite("first_rotor_spin", &MultirotorParams::first_rotor_spin)
      .def_readwrite("thrust_coefficient_n_per_rad2_s2",
                     &MultirotorParams::thrust_coefficient_n_per_rad2_s2)
      .def_readwrite("torque_coefficient_m", &MultirotorParams::torque_coefficient_m)
      .def_readwrite("motor_time_constant_s", &MultirotorParams::motor_time_constant_s)
      .def_readwrite("min_rotor_speed_rad_s", &MultirotorParams::min_rotor_speed_rad_s)
      .def_readwrite("max_rotor_speed_rad_s", &MultirotorParams::max_rotor_speed_rad_s)
      .def_readwrite("propeller_radius_m", &MultirotorParams::propeller_radius_m)
      .def_readwrite("rotor_drag_n_s_per_m_rad", &MultirotorParams::rotor_drag_n_s_per_m_rad)
      .def_readwrite("body_drag_linear_n_s_per_m", &MultirotorParams::body_drag_linear_n_s_per_m)
      .def_readwrite("body_drag_quadratic_n_s2_per_m2",
                     &MultirotorParams::body_drag_quadratic_n_s2_per_m2)
      .def_readwrite("ground_effect_max_gain", &MultirotorParams::ground_effect_max_gain)
      .def_readwrite("guard_radius_m", &MultirotorParams::guard_radius_m)
      .def_readwrite("guard_height_m", &MultirotorParams::guard_height_m)
      .def_readwrite("rest_height_m", &MultirotorParams::rest_height_m)
      .def_readwrite("floor_friction", &MultirotorParams::floor_friction)
      .def_readwrite("max_touchdown_speed_mps", &MultirotorParams::max_touchdown_speed_mps)
      .def_readwrite("power_efficiency", &MultirotorParams::power_efficiency)
      .def_readwrite("gravity_mps2", &MultirotorParams::gravity_mps2);

  py::class_<WindOpening>(m, "WindOpening")
      .def(py::init([](const Vec3& p, const Vec3& n, double radius, double flow) {
             return WindOpening{p, n, radius, flow};
           }),
           py::arg("p_world"), py::arg("normal_world"), py::arg("radius_m"), py::arg("flow_m3_s"))
      .def_readwrite("p_world", &WindOpening::p_world)
      .def_readwrite("normal_world", &WindOpening::normal_world)
      .def_readwrite("radius_m", &WindOpening::radius_m)
      .def_readwrite("flow_m3_s", &WindOpening::flow_m3_s);
  py::class_<WindFieldParams>(m, "WindFieldParams")
      .def(py::init<>())
      .def_readwrite("openings", &WindFieldParams::openings)
      .def_readwrite("mean_world_mps", &WindFieldParams::mean_world_mps)
      .def_readwrite("gust_sigma_mps", &WindFieldParams::gust_sigma_mps)
      .def_readwrite("gust_time_constant_s", &WindFieldParams::gust_time_constant_s)
      .def_readwrite("seed", &WindFieldParams::seed);
  m.def("church_stack_effect", &church_stack_effect, py::arg("flow_m3_s") = 8.0,
        py::arg("gust_sigma_mps") = 0.0, py::arg("seed") = 0);
}

void define_records(py::module_& m) {
  py::class_<MultirotorState>(m, "MultirotorState")
      .def(py::init<>())
      .def_readwrite("p_world", &MultirotorState::p_world)
      .def_readwrite("v_world", &MultirotorState::v_world)
      .def_property(
          "q_world_body", [](const MultirotorState& s) { return wxyz(s.q_world_body); },
          [](MultirotorState& s, const Eigen::Vector4d& q) {
            s.q_world_body = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
          },
          "attitude as (w, x, y, z)")
      .def_readwrite("omega_body", &MultirotorState::omega_body)
      .def_property(
          "rotor_speed_rad_s", [](const MultirotorState& s) { return VecX(s.rotor_speed_rad_s); },
          [](MultirotorState& s, const VecX& w) { s.rotor_speed_rad_s = rotors(w); });
  py::class_<MultirotorOutputs>(m, "MultirotorOutputs")
      .def_readonly("force_body_n", &MultirotorOutputs::force_body_n)
      .def_readonly("torque_body_nm", &MultirotorOutputs::torque_body_nm)
      .def_readonly("a_world_mps2", &MultirotorOutputs::a_world_mps2)
      .def_readonly("specific_force_body_mps2", &MultirotorOutputs::specific_force_body_mps2)
      .def_property_readonly("rotor_thrust_n",
                             [](const MultirotorOutputs& o) { return VecX(o.rotor_thrust_n); })
      .def_readonly("mechanical_power_w", &MultirotorOutputs::mechanical_power_w)
      .def_readonly("electrical_power_w", &MultirotorOutputs::electrical_power_w);
  py::class_<Collision>(m, "Collision")
      .def_readonly("t_s", &Collision::t_s)
      .def_readonly("p_world", &Collision::p_world)
      .def_readonly("contact_world", &Collision::contact_world)
      .def_readonly("speed_mps", &Collision::speed_mps)
      .def_readonly("label", &Collision::label);
  py::class_<MultirotorRun>(m, "MultirotorRun")
      .def_readonly("t_s", &MultirotorRun::t_s)
      .def_readonly("p_world", &MultirotorRun::p_world)
      .def_readonly("v_world", &MultirotorRun::v_world)
      .def_readonly("q_world_body", &MultirotorRun::q_world_body)
      .def_readonly("omega_body", &MultirotorRun::omega_body)
      .def_readonly("rotor_speed_rad_s", &MultirotorRun::rotor_speed_rad_s)
      .def_readonly("steps", &MultirotorRun::steps)
      .def_readonly("collision", &MultirotorRun::collision);
}

}  // namespace

void define_dynamics(py::module_& m) {
  define_dynamics_params(m);
  define_records(m);
  py::class_<WindField>(m, "WindField")
      .def(py::init<const WindFieldParams&>(), py::arg("params") = WindFieldParams{})
      .def_property_readonly("params", &WindField::params)
      .def("steady_at", py::overload_cast<const PointsRef&>(&WindField::steady_at, py::const_),
           py::arg("p_world"))
      .def_property_readonly("gust_world_mps", &WindField::gust_world_mps)
      .def("at", &WindField::at, py::arg("p_world"))
      .def("advance", &WindField::advance, py::arg("dt_s"))
      .def("gusts", &WindField::gusts, py::arg("count"), py::arg("dt_s"),
           py::call_guard<py::gil_scoped_release>())
      .def("reset", &WindField::reset, py::arg("seed"));

  py::class_<ContactMonitor>(m, "ContactMonitor")
      .def(py::init<const World&, const MultirotorParams&, int, double>(), py::arg("world"),
           py::arg("params"), py::arg("rim_points") = 24, py::arg("floor_tolerance_m") = 0.02,
           py::keep_alive<1, 2>())
      .def("check", &ContactMonitor::check, py::arg("vehicle"),
           py::arg("floor_height_m") = kNoFloor)
      .def_property_readonly("guard_points_body", &ContactMonitor::guard_points_body);

  py::class_<Multirotor>(m, "Multirotor")
      .def(py::init<const MultirotorParams&>(), py::arg("params") = MultirotorParams{})
      .def_property_readonly("params", &Multirotor::params)
      .def_property_readonly("state", &Multirotor::state)
      .def("set_state", &Multirotor::set_state, py::arg("state"))
      .def_property_readonly("time_s", &Multirotor::time_s)
      .def(
          "step",
          [](Multirotor& v, double dt_s, const VecX& cmd, const Vec3& wind, double floor) {
            v.step(dt_s, rotors(cmd), wind, floor);
          },
          py::arg("dt_s"), py::arg("rotor_speed_cmd_rad_s"),
          py::arg("wind_world_mps") = Vec3::Zero().eval(), py::arg("floor_height_m") = kNoFloor)
      .def("outputs", &Multirotor::outputs)
      .def_property_readonly("on_floor", &Multirotor::on_floor)
      .def_property_readonly("touchdown_speed_mps", &Multirotor::touchdown_speed_mps)
      .def_property_readonly("rotor_count", &Multirotor::rotor_count)
      .def_property_readonly("rotor_positions_body",
                             [](const Multirotor& v) { return Points(v.rotor_positions_body()); })
      .def_property_readonly("rotor_spins",
                             [](const Multirotor& v) { return VecX(v.rotor_spins()); })
      .def("hover_command", [](const Multirotor& v) { return VecX(v.hover_command()); })
      .def(
          "run",
          [](Multirotor& v, const Eigen::Ref<const RotorCommands>& commands, double dt_s,
             WindField* wind, const Vec3& wind_world, double floor, const ContactMonitor* contact) {
            py::gil_scoped_release unlocked;
            return run(v, commands, dt_s, wind, wind_world, floor, contact);
          },
          py::arg("commands"), py::arg("dt_s"), py::arg("wind") = nullptr,
          py::arg("wind_world_mps") = Vec3::Zero().eval(), py::arg("floor_height_m") = kNoFloor,
          py::arg("contact") = nullptr);
}

}  // namespace dronument::bindings
