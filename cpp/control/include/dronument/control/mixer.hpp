// SPDX-License-Identifier: BSD-3-Clause
// Control allocation: collective thrust and body torques to rotor speeds, with prioritized
// saturation.
#pragma once

#include "dronument/dynamics/multirotor_params.hpp"

namespace dronument {

/// Rows: collective thrust (N) and body torques (N m) about x, y, z.
using Wrench = Eigen::Vector4d;

struct MixerOutput {
  RotorVector rotor_speed_cmd_rad_s;  ///< for Multirotor::step
  RotorVector rotor_thrust_n;
  /// What the rotors deliver at those speeds: thrust (N), torques (N m).
  Wrench achieved = Wrench::Zero();
  bool roll_pitch_limited = false;  ///< roll and pitch torques were scaled down together
  bool thrust_limited = false;      ///< the collective thrust was moved to fit the rotors
  bool yaw_limited = false;         ///< the yaw torque was scaled down
  bool saturated() const { return roll_pitch_limited || thrust_limited || yaw_limited; }
};

/// Per rotor i at body position r_i with spin s_i and thrust T_i = kf w_i^2:
/// thrust = sum T_i, tau_x = sum r_iy T_i, tau_y = -sum r_ix T_i, tau_z = -sum s_i km T_i
/// (the reaction torque of Multirotor's rotors). The wrench is allocated with the
/// pseudo-inverse of that 4 x n matrix. When a rotor thrust leaves [kf w_min^2, kf w_max^2],
/// priorities decide what gives: roll and pitch torque are kept first (they hold the attitude,
/// and with it the direction of all thrust), then the collective thrust, and yaw torque last
/// (the weakest and least urgent axis): roll and pitch are scaled down only if they alone do not
/// fit, the thrust is then moved to the nearest value that fits, and the yaw torque is scaled by
/// the largest factor that still fits.
class Mixer {
 public:
  explicit Mixer(const MultirotorParams& vehicle = {});

  /// Throws std::invalid_argument for a non-finite thrust or torque.
  MixerOutput mix(double thrust_n, const Vec3& torque_body_nm) const;
  MixerOutput mix(const Wrench& wrench) const;

  /// The 4 x n allocation matrix from rotor thrusts (N) to the wrench.
  const Eigen::Matrix<double, 4, Eigen::Dynamic, 0, 4, kMaxRotors>& allocation() const {
    return allocation_;
  }
  double min_rotor_thrust_n() const { return thrust_min_; }
  double max_rotor_thrust_n() const { return thrust_max_; }

 private:
  Eigen::Matrix<double, 4, Eigen::Dynamic, 0, 4, kMaxRotors> allocation_;
  Eigen::Matrix<double, Eigen::Dynamic, 4, 0, kMaxRotors, 4> inverse_;
  double kf_;
  double thrust_min_;
  double thrust_max_;
};

}  // namespace dronument
