// SPDX-License-Identifier: BSD-3-Clause
// Small rotation helpers: exponential map, skew matrices, yaw of a rotation (wrap_angle is in
// dronument/core/pose.hpp).
#pragma once

#include <cmath>

#include <Eigen/Geometry>

#include "dronument/core/pose.hpp"
#include "dronument/core/types.hpp"

namespace dronument {

using Mat3 = Eigen::Matrix3d;

inline Mat3 skew(const Vec3& v) {
  Mat3 s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

/// Rotation matrix of the rotation vector `phi` (axis times angle, radians).
inline Mat3 so3_exp(const Vec3& phi) {
  const double angle = phi.norm();
  if (angle < 1e-12) return Mat3::Identity() + skew(phi);
  return Eigen::AngleAxisd(angle, phi / angle).toRotationMatrix();
}

/// Heading (yaw about world z, ZYX convention) of `R_world_body`.
inline double yaw_of(const Mat3& R_world_body) {
  return std::atan2(R_world_body(1, 0), R_world_body(0, 0));
}

inline Mat3 rot_z(double yaw_rad) {
  return Eigen::AngleAxisd(yaw_rad, Vec3::UnitZ()).toRotationMatrix();
}

/// `R_world_body` without its heading: roll and pitch only (R = Rz(yaw) * tilt).
inline Mat3 tilt_of(const Mat3& R_world_body) {
  return rot_z(-yaw_of(R_world_body)) * R_world_body;
}

}  // namespace dronument
