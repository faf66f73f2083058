// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/estimation/odometry.hpp"

#include <algorithm>
#include <cmath>

#include "dronument/core/check.hpp"

namespace dronument {

void Odometry::advance(double t_s, const Vec3& v_world, double yaw_world_rad, double yaw_rate_rps) {
  require(std::isfinite(t_s) && v_world.allFinite() && std::isfinite(yaw_world_rad) &&
              std::isfinite(yaw_rate_rps),
          "odometry: time, velocity and heading must be finite");
  if (!history_.empty()) {
    require(t_s >= t_s_, "odometry: time went backwards");
    const double dt = t_s - t_s_;
    // Velocity in the vehicle's heading frame, carried into the odometry frame; midpoint heading.
    const Vec3 v_heading = rot_z(-yaw_world_rad) * v_world;
    const double yaw_mid = pose_.yaw + 0.5 * yaw_rate_rps * dt;
    pose_.p += rot_z(yaw_mid) * v_heading * dt;
    pose_.yaw = wrap_angle(pose_.yaw + yaw_rate_rps * dt);
  }
  t_s_ = t_s;
  history_.push_back({t_s, pose_});
  while (history_.size() > 2 && history_.front().t_s < t_s - history_s_) history_.pop_front();
}

void Odometry::set(double t_s, const Pose4& pose) {
  require(std::isfinite(t_s) && pose.p.allFinite() && std::isfinite(pose.yaw),
          "odometry: time and pose must be finite");
  require(history_.empty() || t_s >= t_s_, "odometry: time went backwards");
  pose_ = {pose.p, wrap_angle(pose.yaw)};
  t_s_ = t_s;
  history_.push_back({t_s, pose_});
  while (history_.size() > 2 && history_.front().t_s < t_s - history_s_) history_.pop_front();
}

Pose4 Odometry::at(double t_s) const {
  require(!history_.empty(), "odometry: no samples yet");
  if (t_s <= history_.front().t_s) return history_.front().pose;
  if (t_s >= history_.back().t_s) return history_.back().pose;
  const auto next = std::lower_bound(history_.begin(), history_.end(), t_s,
                                     [](const Sample& s, double t) { return s.t_s < t; });
  const auto prev = next - 1;
  const double w = (t_s - prev->t_s) / std::max(1e-12, next->t_s - prev->t_s);
  Pose4 out;
  out.p = (1 - w) * prev->pose.p + w * next->pose.p;
  out.yaw = wrap_angle(prev->pose.yaw + w * wrap_angle(next->pose.yaw - prev->pose.yaw));
  return out;
}

void Odometry::clear() {
  history_.clear();
  pose_ = {};
  t_s_ = 0.0;
}

}  // namespace dronument
