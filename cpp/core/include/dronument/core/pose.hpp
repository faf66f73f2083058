// SPDX-License-Identifier: BSD-3-Clause
// Poses of the localization: 4-DoF (x, y, z, yaw) in the 3-D map, and 2-D (x, y, yaw) on the
// horizontal plane of the ICP; angles wrapped to (-pi, pi].
#pragma once

#include <cmath>

#include <Eigen/Core>

#include "dronument/core/types.hpp"

namespace dronument {

using Vec2 = Eigen::Vector2d;
/// (x, y, yaw): metres, metres, radians.
using Pose2 = Eigen::Vector3d;

/// Angle wrapped to (-pi, pi].
inline double wrap_angle(double a) {
  return std::remainder(a, 2.0 * M_PI);
}

/// Position (metres) and heading (radians) in some frame: the MCL's state.
struct Pose4 {
  Vec3 p = Vec3::Zero();
  double yaw = 0.0;

  /// this * other: `other` expressed in this pose's heading frame, applied after it.
  Pose4 compose(const Pose4& other) const { return {apply(other.p), wrap_angle(yaw + other.yaw)}; }
  /// The pose that undoes this one.
  Pose4 inverse() const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    const Vec3 back(-(c * p.x() + s * p.y()), -(-s * p.x() + c * p.y()), -p.z());
    return {back, wrap_angle(-yaw)};
  }
  /// Transforms a point given in this pose's heading frame.
  Vec3 apply(const Vec3& p_local) const {
    const double c = std::cos(yaw), s = std::sin(yaw);
    return {p.x() + c * p_local.x() - s * p_local.y(), p.y() + s * p_local.x() + c * p_local.y(),
            p.z() + p_local.z()};
  }
};

}  // namespace dronument
