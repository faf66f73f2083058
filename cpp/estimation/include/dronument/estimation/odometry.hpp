// SPDX-License-Identifier: BSD-3-Clause
// 4-DoF (x, y, z, yaw) poses and dead-reckoning odometry integrated from the navigator's
// velocity and heading rate, immune to the jumps its corrections make.
#pragma once

#include <deque>

#include "dronument/estimation/so3.hpp"

namespace dronument {

/// Position (metres) and heading (radians) in some frame: the MCL's state.
struct Pose4 {
  Vec3 p = Vec3::Zero();
  double yaw = 0.0;

  /// this * other: `other` expressed in this pose's heading frame, applied after it.
  Pose4 compose(const Pose4& other) const;
  /// The pose that undoes this one.
  Pose4 inverse() const;
  /// Transforms a point given in this pose's heading frame.
  Vec3 apply(const Vec3& p_local) const;
};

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
