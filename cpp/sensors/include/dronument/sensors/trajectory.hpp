// SPDX-License-Identifier: BSD-3-Clause
// A flown trajectory: position, velocity, acceleration and yaw over time, with the attitude a
// multirotor must take to follow it (differential flatness: thrust along a + g).
#pragma once

#include <Eigen/Geometry>

#include "dronument/core/types.hpp"

namespace dronument {

using Mat3 = Eigen::Matrix3d;

/// The vehicle's state at one time, world frame (z up), metres and seconds.
struct BodyState {
  double t_s = 0.0;
  Vec3 p_world = Vec3::Zero();
  Vec3 v_world = Vec3::Zero();
  Vec3 a_world = Vec3::Zero();
  Mat3 R_world_body = Mat3::Identity();
  Vec3 omega_body = Vec3::Zero();  ///< angular velocity in the body frame, rad/s
  /// What an ideal accelerometer at the body origin reads (R_world_body^T (a_world - g_world)),
  /// m/s^2; filled by `at`, not by `pose_at`.
  Vec3 specific_force_body = Vec3::Zero();
};

/// Samples (t, p, v, a, yaw) interpolated linearly; attitude from thrust direction and yaw.
class Trajectory {
 public:
  static constexpr double kGravity = 9.80665;

  /// `t_s` strictly increasing (at least two samples); p, v, a N x 3; yaw N (radians). A
  /// multirotor tilts its thrust along a + g; a `level` vehicle (a ground robot, a cart) keeps its
  /// body level and only turns about the vertical.
  Trajectory(const VecX& t_s, const PointsRef& p_world, const PointsRef& v_world,
             const PointsRef& a_world, const VecX& yaw_rad, bool level = false);

  bool level() const { return level_; }
  double t_begin() const { return t_[0]; }
  double t_end() const { return t_[t_.size() - 1]; }
  /// State at `t_s` (clamped to the trajectory's span).
  BodyState at(double t_s) const;
  /// Position and attitude only (no angular velocity): cheaper, for per-beam poses.
  BodyState pose_at(double t_s) const;
  /// Velocity changes by impulses in (t0_s, t1_s]: none, a prescribed trajectory is smooth.
  Vec3 impulse_dv_world(double /*t0_s*/, double /*t1_s*/) const { return Vec3::Zero(); }
  Vec3 impulse_dtheta_body(double /*t0_s*/, double /*t1_s*/) const { return Vec3::Zero(); }
  /// Attitude for acceleration `a_world` and heading `yaw_rad`.
  static Mat3 attitude(const Vec3& a_world, double yaw_rad);
  /// The samples interpolated at `t_s` (clamped to the span): position, velocity,
  /// acceleration and the unwrapped yaw.
  void interpolate(double t_s, Vec3& p, Vec3& v, Vec3& a, double& yaw) const;

 private:
  Mat3 body_attitude(const Vec3& a_world, double yaw_rad) const;

  VecX t_;
  Points p_, v_, a_;
  VecX yaw_;  // unwrapped
  bool level_ = false;
};

}  // namespace dronument
