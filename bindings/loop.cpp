// SPDX-License-Identifier: BSD-3-Clause
#include "columns.hpp"
#include "common.hpp"
#include "dronument/loop/closed_loop.hpp"
#include "walkers.hpp"

namespace dronument::bindings {

namespace {

py::dict record_columns(const ClosedLoop& loop, size_t from) {
  using R = ClosedLoopRecord;
  return Columns<R>(loop.records(), from)
      .add("t_s", [](const R& r) { return r.t_s; })
      .add("p_true_map", [](const R& r) { return r.p_true_map; })
      .add("v_true", [](const R& r) { return r.v_true; })
      .add("yaw_true_rad", [](const R& r) { return r.yaw_true_rad; })
      .add("p_est_map", [](const R& r) { return r.p_est_map; })
      .add("v_est", [](const R& r) { return r.v_est; })
      .add("yaw_est_rad", [](const R& r) { return r.yaw_est_rad; })
      .add("estimate_valid", [](const R& r) { return r.estimate_valid; })
      .add("p_des_map", [](const R& r) { return r.p_des_map; })
      .add("yaw_des_rad", [](const R& r) { return r.yaw_des_rad; })
      .add("p_ref_map", [](const R& r) { return r.p_ref_map; })
      .add("yaw_ref_rad", [](const R& r) { return r.yaw_ref_rad; })
      .add("rotor_speed_cmd_rad_s", [](const R& r) { return r.rotor_speed_cmd_rad_s; })
      .add("control_status", [](const R& r) { return r.control_status; })
      .add("tilt_limited", [](const R& r) { return r.tilt_limited; })
      .add("thrust_limited", [](const R& r) { return r.thrust_limited; })
      .add("mixer_saturated", [](const R& r) { return r.mixer_saturated; })
      .add("fused_status", [](const R& r) { return r.fused_status; })
      .dict();
}

}  // namespace

void define_loop(py::module_& m) {
  using P = ClosedLoopParams;
  py::class_<P>(m, "ClosedLoopParams")
      .def(py::init<>())
      .def_readwrite("dt_s", &P::dt_s)
      .def_readwrite("control_every", &P::control_every)
      .def_readwrite("map_origin_world_m", &P::map_origin_world_m)
      .def_readwrite("floor_height_world_m", &P::floor_height_world_m)
      .def_readwrite("takeoff_sigma", &P::takeoff_sigma)
      .def_readwrite("takeoff_particles", &P::takeoff_particles)
      .def_readwrite("history_horizon_s", &P::history_horizon_s)
      .def_readwrite("vehicle", &P::vehicle)
      .def_readwrite("sensors", &P::sensors)
      .def_readwrite("pipeline", &P::pipeline)
      .def_readwrite("so3", &P::so3)
      .def_readwrite("rate", &P::rate)
      .def_readwrite("wind", &P::wind);

  const auto release = py::call_guard<py::gil_scoped_release>();
  py::class_<ClosedLoop>(m, "ClosedLoop")
      .def(py::init([](const World& world, const WalkerRows& walkers, double dust,
                       const OccupancyMap& map, const PointsRef& points_map,
                       const Trajectory& desired_map, const ClosedLoopParams& params,
                       uint64_t seed) {
             std::vector<Walker> people = walkers_from(walkers);
             py::gil_scoped_release unlocked;
             return std::make_unique<ClosedLoop>(world, std::move(people), Dust{dust}, map,
                                                 points_map, desired_map, params, seed);
           }),
           py::arg("world"), py::arg("walkers"), py::arg("dust_probability"), py::arg("map"),
           py::arg("points_map"), py::arg("desired_map"), py::arg("params"), py::arg("seed"),
           py::keep_alive<1, 2>(), py::keep_alive<1, 5>())
      .def("step", &ClosedLoop::step, release)
      .def("run_until", &ClosedLoop::run_until, py::arg("t_s"), release)
      .def_property_readonly("t_s", &ClosedLoop::t_s)
      .def_property_readonly("steps", &ClosedLoop::steps)
      .def_property_readonly("record_count", [](const ClosedLoop& l) { return l.records().size(); })
      .def("records", &record_columns, py::arg("start") = 0)
      .def_property_readonly("collision", &ClosedLoop::collision)
      .def_property_readonly("p_est_map",
                             [](const ClosedLoop& l) { return Vec3(l.estimate_map().p_world); })
      .def_property_readonly("p_true_world",
                             [](const ClosedLoop& l) { return Vec3(l.vehicle().state().p_world); })
      .def_property_readonly("on_floor", [](const ClosedLoop& l) { return l.vehicle().on_floor(); })
      .def_property_readonly("rotor_count",
                             [](const ClosedLoop& l) { return l.vehicle().rotor_count(); });
}

}  // namespace dronument::bindings
