// SPDX-License-Identifier: BSD-3-Clause
// The true states a vehicle has flown through, recorded as they happen (from the dynamics in
// closed loop), for sensors that measure at times between the recorded steps.
#pragma once

#include <deque>

#include "dronument/sensors/trajectory.hpp"

namespace dronument {

/// States appended at increasing times and interpolated between them: linearly for position,
/// velocity, acceleration, angular velocity and specific force, by slerp for the attitude.
/// Samples older than `horizon_s` before the newest are dropped (memory stays bounded); queries
/// outside the kept span are clamped to it, as `Trajectory` clamps to its span.
class StateHistory {
 public:
  /// `horizon_s`: how far back from the newest state samples are kept (positive).
  explicit StateHistory(double horizon_s = 5.0);

  /// Appends the state at `t_s` (after the newest one). `q_world_body` is normalized;
  /// `specific_force_body` is what an ideal accelerometer at the body origin reads, m/s^2. Throws
  /// if time does not increase or a value is not finite.
  /// `impulse_dv_world`: a velocity change in the step ending at `t_s` that the acceleration
  /// does not carry (a touchdown on the floor), for the accelerometers; `impulse_dtheta_body`
  /// the same for the attitude (the legs levelling the airframe), for the gyros.
  void append(double t_s, const Vec3& p_world, const Vec3& v_world, const Vec3& a_world,
              const Eigen::Quaterniond& q_world_body, const Vec3& omega_body,
              const Vec3& specific_force_body, const Vec3& impulse_dv_world = Vec3::Zero(),
              const Vec3& impulse_dtheta_body = Vec3::Zero());
  /// The same from a full state (`R_world_body` a rotation).
  void append(const BodyState& state);

  bool empty() const { return samples_.empty(); }
  size_t size() const { return samples_.size(); }
  double horizon_s() const { return horizon_s_; }
  /// The kept span; throws when empty.
  double t_begin() const;
  double t_end() const;
  /// Whether older samples have been dropped (queries before `t_begin` would be clamped).
  bool dropped() const { return dropped_; }

  /// Full state at `t_s` (clamped to the kept span).
  BodyState at(double t_s) const;
  /// Position and attitude (with velocity and acceleration): for per-beam poses.
  BodyState pose_at(double t_s) const;
  /// The sum of the impulses' velocity changes of the samples in (t0_s, t1_s].
  Vec3 impulse_dv_world(double t0_s, double t1_s) const;
  /// The attitude impulses' rotation vectors summed over (t0_s, t1_s] (body frame).
  Vec3 impulse_dtheta_body(double t0_s, double t1_s) const;

 private:
  struct Sample {
    double t_s;
    Vec3 p_world, v_world, a_world;
    Eigen::Quaterniond q_world_body;
    Vec3 omega_body, specific_force_body, impulse_dv_world, impulse_dtheta_body;
  };
  // The sample index i and weight w with t between samples i and i + 1 (w = 0 with one sample).
  void locate(double t_s, size_t& i, double& w) const;

  double horizon_s_;
  std::deque<Sample> samples_;
  bool dropped_ = false;
};

}  // namespace dronument
