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
      .add("v_ref", [](const R& r) { return r.v_ref; })
      .add("a_ref", [](const R& r) { return r.a_ref; })
      .add("j_ref", [](const R& r) { return r.j_ref; })
      .add("yaw_ref_rad", [](const R& r) { return r.yaw_ref_rad; })
      .add("thrust_cmd_n", [](const R& r) { return r.thrust_cmd_n; })
      .add("tilt_des_rad", [](const R& r) { return r.tilt_des_rad; })
      .add("tilt_true_rad", [](const R& r) { return r.tilt_true_rad; })
      .add("omega_cmd_body_rad_s", [](const R& r) { return r.omega_cmd_body_rad_s; })
      .add("rotor_speed_cmd_rad_s", [](const R& r) { return r.rotor_speed_cmd_rad_s; })
      .add("rotor_speed_rad_s", [](const R& r) { return r.rotor_speed_rad_s; })
      .add("tracker_status",
           [](const R& r) {
             Eigen::Vector4d s;
             for (int a = 0; a < kTrackerAxes; ++a) s[a] = double(r.tracker_status[size_t(a)]);
             return s;
           })
      .add("tracker_iterations", [](const R& r) { return r.tracker_iterations; })
      .add("tracker_solve_s", [](const R& r) { return r.tracker_solve_s; })
      .add("control_status", [](const R& r) { return r.control_status; })
      .add("tilt_limited", [](const R& r) { return r.tilt_limited; })
      .add("thrust_limited", [](const R& r) { return r.thrust_limited; })
      .add("mixer_saturated", [](const R& r) { return r.mixer_saturated; })
      .add("fused_status", [](const R& r) { return r.fused_status; })
      .add("phase", [](const R& r) { return r.phase; })
      .add("safety_action", [](const R& r) { return r.safety_action; })
      .add("safety_state", [](const R& r) { return r.safety_state; })
      .add("safety_demanded", [](const R& r) { return r.safety_demanded; })
      .add("safety_checks", [](const R& r) { return int64_t(r.safety_checks); })
      .add("obstacle_distance_m", [](const R& r) { return r.obstacle_distance_m; })
      .add("stopping_distance_m", [](const R& r) { return r.stopping_distance_m; })
      .add("mcl_disagreement_m", [](const R& r) { return r.mcl_disagreement_m; })
      .add("battery_soc", [](const R& r) { return r.battery_soc; })
      .dict();
}

// records[start:]'s MPC horizons as N x steps x 4 (x, y, z, heading; map frame); N x 0 x 4
// for the direct stage.
py::array horizon_array(const ClosedLoop& loop, size_t start) {
  const std::vector<HorizonSamples>& h = loop.horizons();
  start = std::min(start, h.size());
  const py::ssize_t n = py::ssize_t(h.size() - start);
  const py::ssize_t steps = n > 0 ? py::ssize_t(h[start].rows()) : 0;
  py::array_t<double> out({n, steps, py::ssize_t(kTrackerAxes)});
  double* data = out.mutable_data();
  for (size_t k = start; k < h.size(); ++k) {
    for (py::ssize_t i = 0; i < steps; ++i)
      for (int a = 0; a < kTrackerAxes; ++a)
        *data++ = i < py::ssize_t(h[k].rows()) ? h[k](i, a) : std::nan("");
  }
  return std::move(out);
}

}  // namespace

void define_loop(py::module_& m) {
  py::enum_<ReferenceStage>(m, "ReferenceStage")
      .value("mpc", ReferenceStage::kMpc)
      .value("direct", ReferenceStage::kDirect);
  py::enum_<FlightPhase>(m, "FlightPhase")
      .value("grounded", FlightPhase::kGrounded)
      .value("flying", FlightPhase::kFlying)
      .value("landed", FlightPhase::kLanded);
  py::enum_<FlightEnd>(m, "FlightEnd")
      .value("flying", FlightEnd::kFlying)
      .value("collision", FlightEnd::kCollision)
      .value("touchdown", FlightEnd::kTouchdown)
      .value("disarmed", FlightEnd::kDisarmed);
  py::enum_<FaultKind>(m, "FaultKind")
      .value("stream_loss", FaultKind::kStreamLoss)
      .value("stream_freeze", FaultKind::kStreamFreeze)
      .value("stream_blank", FaultKind::kStreamBlank)
      .value("estimate_drift", FaultKind::kEstimateDrift)
      .value("estimate_jump", FaultKind::kEstimateJump)
      .value("estimate_nan", FaultKind::kEstimateNan)
      .value("covariance_growth", FaultKind::kCovarianceGrowth)
      .value("battery_sag", FaultKind::kBatterySag)
      .value("motor_loss", FaultKind::kMotorLoss)
      .value("reference_runaway", FaultKind::kReferenceRunaway)
      .value("stream_rate_drop", FaultKind::kStreamRateDrop)
      .value("false_fix", FaultKind::kFalseFix);
  py::enum_<SensorStream>(m, "SensorStream")
      .value("lidar", SensorStream::kLidar)
      .value("imu", SensorStream::kImu)
      .value("range_down", SensorStream::kRangeDown)
      .value("range_up", SensorStream::kRangeUp)
      .value("depth", SensorStream::kDepth);
  using F = FaultDrill;
  py::class_<F>(m, "FaultDrill")
      .def(py::init<>())
      .def_readwrite("kind", &F::kind)
      .def_readwrite("onset_s", &F::onset_s)
      .def_readwrite("duration_s", &F::duration_s)
      .def_readwrite("size", &F::size)
      .def_readwrite("stream", &F::stream)
      .def_readwrite("direction", &F::direction)
      .def_readwrite("rotor", &F::rotor);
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
      .def_readwrite("wind", &P::wind)
      .def_readwrite("reference_stage", &P::reference_stage)
      .def_readwrite("tracker", &P::tracker)
      .def_readwrite("touchdown_thrust_fraction", &P::touchdown_thrust_fraction)
      .def_readwrite("touchdown_time_s", &P::touchdown_time_s)
      .def_readwrite("supervise", &P::supervise)
      .def_readwrite("safety", &P::safety)
      .def_readwrite("battery", &P::battery)
      .def_readwrite("failsafe_descent_mps", &P::failsafe_descent_mps)
      .def_readwrite("failsafe_gain_n_s_per_m", &P::failsafe_gain_n_s_per_m)
      .def_readwrite("failsafe_damping_per_s", &P::failsafe_damping_per_s);

  m.def(
      "fly_tracked_with_perfect_state",
      [](const MultirotorParams& vehicle, FlightControl& control, const Trajectory& desired,
         ReferenceStage stage, const TrackerParams& tracker, const MultirotorState& start,
         long steps, double dt_s, int control_every) {
        py::gil_scoped_release unlocked;
        std::unique_ptr<ReferenceTracker> s;
        if (stage == ReferenceStage::kMpc) {
          if (std::abs(tracker.control_period_s - dt_s * control_every) > 1e-9)
            throw std::invalid_argument("tracker.control_period_s must equal dt_s * control_every");
          s = std::make_unique<MpcReference>(desired, tracker);
        } else
          s = std::make_unique<DirectReference>(desired);
        Points refs;
        Points p = fly_tracked_with_perfect_state(vehicle, control, *s, start, desired.t_begin(),
                                                  steps, dt_s, control_every, &refs);
        return std::make_pair(p, refs);
      },
      py::arg("vehicle"), py::arg("control"), py::arg("desired"), py::arg("stage"),
      py::arg("tracker"), py::arg("start"), py::arg("steps"), py::arg("dt_s"),
      py::arg("control_every"),
      "True positions and the stage's reference positions (N x 3 each) of a vehicle flying "
      "`desired` through the reference stage with its true state fed back");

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
      .def("horizons", &horizon_array, py::arg("start") = 0)
      .def_property_readonly("horizon_times_s",
                             [](const ClosedLoop& l) -> Eigen::VectorXd {
                               if (auto* mpc = dynamic_cast<const MpcReference*>(&l.tracker()))
                                 return mpc->tracker().horizon_times_s();
                               return Eigen::VectorXd();
                             })
      .def_property_readonly("collision", &ClosedLoop::collision)
      .def_property_readonly("end", &ClosedLoop::end)
      .def_property_readonly("phase", &ClosedLoop::phase)
      .def("command", &ClosedLoop::command, py::arg("command"))
      .def("set_operator_link", &ClosedLoop::set_operator_link, py::arg("up"))
      .def("set_point", &ClosedLoop::set_point, py::arg("p_map"), py::arg("yaw_rad"))
      .def_property_readonly("flown_set_point",
                             [](const ClosedLoop& l) { return Vec3(l.flown_set_point()); })
      .def_property_readonly("set_point_limited", &ClosedLoop::set_point_limited)
      .def_property_readonly("landing_replans", &ClosedLoop::landing_replans)
      .def_property_readonly("landing_holds", &ClosedLoop::landing_holds)
      .def_property_readonly("landing_spot_map",
                             [](const ClosedLoop& l) { return Vec3(l.landing_spot_map()); })
      .def_property_readonly("desired_t_end_s",
                             [](const ClosedLoop& l) { return l.desired().t_end(); })
      .def(
          "filter_set_point",
          [](const ClosedLoop& l, const Vec3& from, const Vec3& to) {
            bool limited = false;
            Vec3 p = l.filter_set_point(from, to, limited);
            return std::make_pair(p, limited);
          },
          py::arg("from_map"), py::arg("to_map"))
      .def_property_readonly("safety_status", &ClosedLoop::safety_status)
      .def_property_readonly("battery", &ClosedLoop::battery)
      .def_property_readonly("reaction", &ClosedLoop::reaction)
      .def("add_fault", &ClosedLoop::add_fault, py::arg("fault"),
           "Schedules a fault (kind, onset, duration, size, stream, direction, rotor)")
      .def_property_readonly("touchdown_t_s", &ClosedLoop::touchdown_t_s)
      .def_property_readonly("localizer", &ClosedLoop::localizer,
                             py::return_value_policy::reference_internal,
                             "The localization pipeline the loop runs (its estimates, target)")
      .def_property_readonly("p_est_map",
                             [](const ClosedLoop& l) { return Vec3(l.estimate_map().p_world); })
      .def_property_readonly("p_true_world",
                             [](const ClosedLoop& l) { return Vec3(l.vehicle().state().p_world); })
      .def_property_readonly("on_floor", [](const ClosedLoop& l) { return l.vehicle().on_floor(); })
      .def_property_readonly("rotor_count",
                             [](const ClosedLoop& l) { return l.vehicle().rotor_count(); })
      .def("set_mission", &ClosedLoop::set_mission, py::arg("trajectory"), release,
           "The mission's desired trajectory (map frame) from now on; RuntimeError while a "
           "supervisor's reaction is flown or the mode is not autonomous, ValueError when it "
           "begins after now")
      .def(
          "depth_frame",
          [](const ClosedLoop& l) {
            const DepthFrame& f = l.depth_frame();
            py::array_t<bool> supported(py::ssize_t(f.supported.size()));
            std::copy(f.supported.begin(), f.supported.end(), supported.mutable_data());
            py::dict d;
            d["stamp_s"] = f.stamp_s;
            d["origin_m"] = Vec3(f.origin_map);
            d["directions"] = Points(f.directions_map);
            d["range_m"] = VecX(f.range_m);
            d["supported"] = supported;
            return d;
          },
          "The newest depth frame placed with the estimate (map frame): stamp_s (NaN: none), "
          "origin_m (3,), directions (N, 3, unit), range_m (N, along the ray, NaN: no return), "
          "supported (N, a surface rather than a lone speckle)");
}

}  // namespace dronument::bindings
