// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/sensors/trajectory.hpp"

#include <algorithm>
#include <cmath>

#include "dronument/core/check.hpp"

namespace dronument {

Trajectory::Trajectory(const VecX& t_s, const PointsRef& p_world, const PointsRef& v_world,
                       const PointsRef& a_world, const VecX& yaw_rad, bool level)
    : t_(t_s), p_(p_world), v_(v_world), a_(a_world), yaw_(yaw_rad), level_(level) {
  const Eigen::Index n = t_.size();
  require(n >= 2, "a trajectory needs at least two samples");
  require(p_.rows() == n && v_.rows() == n && a_.rows() == n && yaw_.size() == n,
          "trajectory arrays must all have one row per time stamp");
  require_finite(t_, "t_s");
  require_finite(p_, "p_world");
  require_finite(v_, "v_world");
  require_finite(a_, "a_world");
  require_finite(yaw_, "yaw_rad");
  for (Eigen::Index i = 1; i < n; ++i) {
    if (!(t_[i] > t_[i - 1])) {
      throw std::invalid_argument("trajectory time goes backwards or repeats at sample " +
                                  std::to_string(i));
    }
    // Unwrap yaw so that interpolation takes the short way round.
    yaw_[i] = yaw_[i - 1] + std::remainder(yaw_[i] - yaw_[i - 1], 2.0 * M_PI);
  }
}

void Trajectory::interpolate(double t_s, Vec3& p, Vec3& v, Vec3& a, double& yaw) const {
  const double t = std::clamp(t_s, t_begin(), t_end());
  const auto it = std::upper_bound(t_.data(), t_.data() + t_.size(), t);
  const Eigen::Index i =
      std::clamp<Eigen::Index>(Eigen::Index(it - t_.data()) - 1, 0, t_.size() - 2);
  const double w = (t - t_[i]) / (t_[i + 1] - t_[i]);
  p = ((1 - w) * p_.row(i) + w * p_.row(i + 1)).transpose();
  v = ((1 - w) * v_.row(i) + w * v_.row(i + 1)).transpose();
  a = ((1 - w) * a_.row(i) + w * a_.row(i + 1)).transpose();
  yaw = (1 - w) * yaw_[i] + w * yaw_[i + 1];
}

Mat3 Trajectory::attitude(const Vec3& a_world, double yaw_rad) {
  Vec3 z = a_world + Vec3(0, 0, kGravity);
  z = z.norm() > 1e-6 ? z.normalized() : Vec3::UnitZ();
  const Vec3 x_heading(std::cos(yaw_rad), std::sin(yaw_rad), 0.0);
  Vec3 y = z.cross(x_heading);
  y = y.norm() > 1e-9 ? y.normalized() : Vec3::UnitY();
  Mat3 R;
  R.col(0) = y.cross(z);
  R.col(1) = y;
  R.col(2) = z;
  return R;
}

Mat3 Trajectory::body_attitude(const Vec3& a_world, double yaw_rad) const {
  return level_ ? Mat3(Eigen::AngleAxisd(yaw_rad, Vec3::UnitZ())) : attitude(a_world, yaw_rad);
}

BodyState Trajectory::pose_at(double t_s) const {
  BodyState s;
  s.t_s = t_s;
  double yaw;
  interpolate(t_s, s.p_world, s.v_world, s.a_world, yaw);
  s.R_world_body = body_attitude(s.a_world, yaw);
  return s;
}

BodyState Trajectory::at(double t_s) const {
  BodyState s = pose_at(t_s);
  // Angular velocity from the attitude change over a short symmetric interval.
  const double h = 2e-3;
  Vec3 p, v, a;
  double y0, y1;
  interpolate(t_s - h, p, v, a, y0);
  const Mat3 R0 = body_attitude(a, y0);
  interpolate(t_s + h, p, v, a, y1);
  const Mat3 R1 = body_attitude(a, y1);
  const Eigen::AngleAxisd delta(R0.transpose() * R1);
  const double span = std::min(t_s + h, t_end()) - std::max(t_s - h, t_begin());
  s.omega_body = span > 0 ? Vec3(delta.axis() * delta.angle() / span) : Vec3::Zero();
  s.specific_force_body = s.R_world_body.transpose() * (s.a_world + Vec3(0, 0, kGravity));
  return s;
}

}  // namespace dronument
