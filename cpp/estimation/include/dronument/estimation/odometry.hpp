// SPDX-License-Identifier: BSD-3-Clause
// Dead-reckoning odometry (4-DoF poses, dronument/core/pose.hpp) integrated from the
// navigator's velocity and heading rate, immune to the jumps its corrections make.
#pragma once

#include <deque>

#include "dronument/core/pose.hpp"
#include "dronument/estimation/so3.hpp"

namespace dronument {

/// Odometry in its own frame, integrated at IMU rate; keeps a short history so that any time
/// within it (a lidar beam's time) has a pose.
class Odometry {
 public:
  explicit Odometry(double history_s = 2.0) : history_s_(history_s) {}

  /// Integrates to `t_s` with the world velocity and heading of the navigator and the heading
  /// rate (rad/s). The first call only sets the time.
  void advance(double t_s, const Vec3& v_world, double yaw_world_rad, double yaw_rate_rps);
  /// Takes a pose from an external odometry source (wheels, a replayed log) at `t_s`.
  void set(double t_s, const Pose4& pose);
  const Pose4& pose() const { return pose_; }
  double t_s() const { return t_s_; }
  bool empty() const { return history_.empty(); }
  /// Pose at `t_s`, interpolated in the history (clamped at its ends).
  Pose4 at(double t_s) const;
  void clear();

 private:
  struct Sample {
    double t_s;
    Pose4 pose;
  };
  double history_s_;
  double t_s_ = 0.0;
  Pose4 pose_;
  std::deque<Sample> history_;
};

}  // namespace dronument
