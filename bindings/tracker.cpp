// SPDX-License-Identifier: BSD-3-Clause
#include <optional>

#include "common.hpp"
#include "dronument/tracker/mpc_tracker.hpp"

namespace dronument::bindings {

namespace {

void define_tracker_params(py::module_& m) {
  py::class_<AxisLimits>(m, "AxisLimits")
      .def(py::init<>())
      .def_readwrite("speed", &AxisLimits::speed)
      .def_readwrite("acceleration", &AxisLimits::acceleration)
      .def_readwrite("jerk", &AxisLimits::jerk)
      .def_readwrite("snap", &AxisLimits::snap);
  py::class_<TrackerParams>(m, "TrackerParams")
      .def(py::init<>())
      .def_readwrite("control_period_s", &TrackerParams::control_period_s)
      .def_readwrite("horizon_steps", &TrackerParams::horizon_steps)
      .def_readwrite("horizon_step_s", &TrackerParams::horizon_step_s)
      .def_readwrite("weight_position", &TrackerParams::weight_position)
      .def_readwrite("weight_velocity", &TrackerParams::weight_velocity)
      .def_readwrite("weight_acceleration", &TrackerParams::weight_acceleration)
      .def_readwrite("weight_jerk", &TrackerParams::weight_jerk)
      .def_readwrite("weight_snap", &TrackerParams::weight_snap)
      .def_readwrite("braking_weight_velocity", &TrackerParams::braking_weight_velocity)
      .def_readwrite("braking_samples", &TrackerParams::braking_samples)
      .def_readwrite("relaxed_steps", &TrackerParams::relaxed_steps)
      .def_readwrite("slack_weight_linear", &TrackerParams::slack_weight_linear)
      .def_readwrite("slack_weight_quadratic", &TrackerParams::slack_weight_quadratic)
      .def_readwrite("snap_tolerance", &TrackerParams::snap_tolerance)
      .def_readwrite("max_iterations", &TrackerParams::max_iterations)
      .def_readwrite("warm_start", &TrackerParams::warm_start)
      .def_readwrite("snap_feedforward", &TrackerParams::snap_feedforward)
      .def_readwrite("horizontal", &TrackerParams::horizontal)
      .def_readwrite("ascending", &TrackerParams::ascending)
      .def_readwrite("descending", &TrackerParams::descending)
      .def_readwrite("heading", &TrackerParams::heading);
}

// Optional derivative samples: None leaves them zero.
HorizonSamples samples(const std::optional<HorizonSamples>& m) {
  return m ? *m : HorizonSamples();
}

}  // namespace

void define_tracker(py::module_& m) {
  define_tracker_params(m);
  py::enum_<QpStatus>(m, "QpStatus")
      .value("solved", QpStatus::solved)
      .value("softened", QpStatus::softened)
      .value("max_iterations", QpStatus::max_iterations)
      .value("infeasible", QpStatus::infeasible);
  py::class_<TrackerOutput>(m, "TrackerOutput")
      .def_readonly("t_s", &TrackerOutput::t_s)
      .def_readonly("reference", &TrackerOutput::reference)
      .def_readonly("horizon", &TrackerOutput::horizon)
      .def_readonly("status", &TrackerOutput::status)
      .def_readonly("iterations", &TrackerOutput::iterations)
      .def_readonly("solve_time_s", &TrackerOutput::solve_time_s)
      .def_readonly("braking", &TrackerOutput::braking);
  py::class_<MpcTracker>(m, "MpcTracker")
      .def(py::init<const TrackerParams&>(), py::arg("params") = TrackerParams{})
      .def_property_readonly("params", &MpcTracker::params)
      .def_property_readonly("horizon_times_s", &MpcTracker::horizon_times_s)
      .def_property_readonly("state", &MpcTracker::state)
      .def("reset", &MpcTracker::reset, py::arg("state"))
      .def(
          "update",
          [](MpcTracker& t, double t_s, const HorizonSamples& position,
             const std::optional<HorizonSamples>& velocity,
             const std::optional<HorizonSamples>& acceleration,
             const std::optional<HorizonSamples>& jerk) {
            const DesiredHorizon desired{position, samples(velocity), samples(acceleration),
                                         samples(jerk)};
            py::gil_scoped_release unlocked;
            return t.update(t_s, desired);
          },
          py::arg("t_s"), py::arg("position"), py::arg("velocity") = py::none(),
          py::arg("acceleration") = py::none(), py::arg("jerk") = py::none())
      .def(
          "axis_qp",
          [](const MpcTracker& t, int axis) {
            AxisQp qp = t.axis_qp(axis);
            py::dict out;
            out["H"] = std::move(qp.H);
            out["f"] = std::move(qp.f);
            out["A"] = std::move(qp.A);
            out["lower"] = std::move(qp.lower);
            out["upper"] = std::move(qp.upper);
            out["solution"] = std::move(qp.solution);
            out["objective"] = qp.objective;
            out["softened"] = qp.softened;
            return out;
          },
          py::arg("axis"));
}

}  // namespace dronument::bindings
