// SPDX-License-Identifier: BSD-3-Clause
// What the controllers read: the estimated state and the reference to track, and their status.
#pragma once

#include <Eigen/Geometry>

#include "dronument/core/types.hpp"

namespace dronument {

/// Outcome of a controller update. Anything but kOk comes with a finite safe command that the
/// safety supervisor is expected to act on.
enum class ControlStatus {
  kOk,
  /// The desired force points at or below the horizon (a tilt of 90 deg or more): the command
  /// is level at the current heading with hover thrust.
  kUnreachableTilt,
  /// A NaN or infinite value in the estimate or the reference: hover thrust, level at the
  /// estimated heading when the attitude is finite, else zero body rates.
  kInvalidInput,
};

/// The vehicle's state as an estimator sees it (never ground truth, by contract). World z up.
struct StateEstimate {
  Vec3 p_world = Vec3::Zero();
  Vec3 v_world = Vec3::Zero();
  Eigen::Quaterniond q_world_body = Eigen::Quaterniond::Identity();
  Vec3 omega_body = Vec3::Zero();  ///< body rates, rad/s
};

/// A smooth reference (a tracker's output): position to jerk in the world frame, heading (yaw of
/// the body x axis about world z, rad) and its rate.
struct TrackingReference {
  Vec3 p_world = Vec3::Zero();
  Vec3 v_world = Vec3::Zero();
  Vec3 a_world = Vec3::Zero();
  Vec3 j_world = Vec3::Zero();
  double heading_rad = 0.0;
  double heading_rate_rad_s = 0.0;
};

}  // namespace dronument
