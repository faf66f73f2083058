// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/loop/mpc_reference.hpp"

#include <cmath>
#include <limits>

#include "dronument/core/check.hpp"
#include "dronument/estimation/so3.hpp"

namespace dronument {

DesiredHorizon desired_horizon(const Trajectory& desired, double t_s,
                               const Eigen::VectorXd& horizon_times_s, double h_s) {
  const Eigen::Index n = horizon_times_s.size();
  DesiredHorizon d;
  d.position.resize(n, kTrackerAxes);
  d.velocity.resize(n, kTrackerAxes);
  d.acceleration.resize(n, kTrackerAxes);
  d.jerk.resize(n, kTrackerAxes);
  for (Eigen::Index k = 0; k < n; ++k) {
    const TrackingReference r = reference_at(desired, t_s + horizon_times_s[k], h_s);
    d.position.row(k) << r.p_world.transpose(), r.heading_rad;
    d.velocity.row(k) << r.v_world.transpose(), r.heading_rate_rad_s;
    d.acceleration.row(k) << r.a_world.transpose(), 0.0;
    d.jerk.row(k) << r.j_world.transpose(), 0.0;
  }
  return d;
}

TrackingReference tracking_reference(const TrackerState& s) {
  TrackingReference r;
  r.p_world = s.block<3, 1>(0, 0);
  r.v_world = s.block<3, 1>(0, 1);
  r.a_world = s.block<3, 1>(0, 2);
  r.j_world = s.block<3, 1>(0, 3);
  r.heading_rad = s(kHeadingAxis, 0);
  r.heading_rate_rad_s = s(kHeadingAxis, 1);
  return r;
}

MpcReference::MpcReference(const Trajectory& desired, const TrackerParams& params)
    : desired_(desired), mpc_(params) {}

TrackingReference MpcReference::track(double t_s, const StateEstimate& estimate) {
  if (!started_) {
    require(estimate.p_world.allFinite() && estimate.v_world.allFinite() &&
                estimate.q_world_body.coeffs().allFinite(),
            "MpcReference: the first estimate must be finite to place the virtual vehicle");
    TrackerState x0 = TrackerState::Zero();
    x0.block<3, 1>(0, 0) = estimate.p_world;
    x0.block<3, 1>(0, 1) = estimate.v_world;
    x0(kHeadingAxis, 0) = yaw_of(estimate.q_world_body.toRotationMatrix());
    mpc_.reset(x0);
    started_ = true;
  }
  last_ = mpc_.update(t_s, desired_horizon(desired_, t_s, mpc_.horizon_times_s()));
  return tracking_reference(last_.reference);
}

Points fly_tracked_with_perfect_state(const MultirotorParams& vehicle, FlightControl& control,
                                      ReferenceTracker& stage, const MultirotorState& start,
                                      double t0_s, long steps, double dt_s, int control_every,
                                      Points* references) {
  require(dt_s > 0.0 && std::isfinite(dt_s),
          "fly_tracked_with_perfect_state: dt_s must be positive");
  require(steps >= 0 && control_every >= 1,
          "fly_tracked_with_perfect_state: steps >= 0 and control_every >= 1");
  Multirotor body(vehicle);
  body.set_state(start);
  Points p(steps, 3);
  if (references) references->resize(steps, 3);
  StateEstimate estimate;
  TrackingReference reference;
  const double no_floor = -std::numeric_limits<double>::infinity();
  for (long k = 0; k < steps; ++k) {
    const MultirotorState& s = body.state();
    estimate.p_world = s.p_world;
    estimate.v_world = s.v_world;
    estimate.q_world_body = s.q_world_body;
    estimate.omega_body = s.omega_body;
    if (k % control_every == 0) reference = stage.track(t0_s + double(k) * dt_s, estimate);
    const FlightControlOutput out = control.step(estimate, reference, dt_s);
    body.step(dt_s, out.rotor_speed_cmd_rad_s, Vec3::Zero(), no_floor);
    p.row(k) = body.state().p_world.transpose();
    if (references) references->row(k) = reference.p_world.transpose();
  }
  return p;
}

}  // namespace dronument
