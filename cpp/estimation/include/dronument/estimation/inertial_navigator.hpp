// SPDX-License-Identifier: BSD-3-Clause
// Inertial navigation as an autopilot runs it: an error-state Kalman filter over attitude,
// velocity, position and both IMU biases, propagated by the (averaged) IMUs and corrected by
// gravity (when the vehicle is not accelerating much), position fixes and heading fixes.
#pragma once

#include <Eigen/Core>

#include "dronument/estimation/so3.hpp"

namespace dronument {

/// Noise model and gates of the navigator. Densities per IMU; `imu_count` IMUs are averaged.
struct InertialParams {
  double gyro_noise_density = 2.4e-4;   ///< rad/s/sqrt(Hz)
  double accel_noise_density = 2.0e-3;  ///< m/s^2/sqrt(Hz)
  double gyro_bias_walk = 2.0e-5;       ///< rad/s^2/sqrt(Hz)
  double accel_bias_walk = 3.0e-4;      ///< m/s^3/sqrt(Hz)
  int imu_count = 3;
  double initial_gyro_bias_rps = 5.0e-3;  ///< 1-sigma prior of the gyro bias
  double initial_accel_bias_mps2 = 0.1;   ///< 1-sigma prior of the accelerometer bias
  /// The accelerometer read as gravity (the tilt reference): its noise, and the gate on the
  /// estimated world acceleration |R f - g| beyond which it is not used.
  double gravity_noise_mps2 = 0.5;
  double gravity_gate_mps2 = 0.1;
};

/// 15-state error-state EKF: error [dtheta (body), dv, dp, dbias_gyro, dbias_accel].
class InertialNavigator {
 public:
  using Mat15 = Eigen::Matrix<double, 15, 15>;

  explicit InertialNavigator(const InertialParams& params = {});

  /// Starts at rest: roll and pitch from the specific force `accel_mps2` (body frame), the given
  /// heading, position and their 1-sigma uncertainties.
  void initialize(double t_s, const Vec3& accel_mps2, double yaw_rad, const Vec3& p_world,
                  double sigma_p_m, double sigma_yaw_rad);
  bool initialized() const { return initialized_; }
  /// Moves the navigation frame so that the vehicle is at `p_world` with heading `yaw_rad`
  /// (velocity turned with it), with new 1-sigma uncertainties of position and heading: how a
  /// global fix re-anchors dead reckoning that ran in its own frame.
  void reanchor(const Vec3& p_world, double yaw_rad, double sigma_p_m, double sigma_yaw_rad);
  /// Moves the position by `dp_world`, everything else kept (a fault drill's false fix).
  void shift(const Vec3& dp_world) { p_ += dp_world; }

  /// Propagates to `t_s` with the mean gyro (rad/s) and specific force (m/s^2) of the IMUs.
  /// Throws std::invalid_argument if time goes backwards or a reading is not finite.
  void propagate(double t_s, const Vec3& gyro_rps, const Vec3& accel_mps2);
  /// Position fix in the world frame with its covariance. Returns false when gated out
  /// (Mahalanobis distance squared above `gate`).
  bool correct_position(const Vec3& p_world, const Mat3& covariance, double gate = 1e9);
  /// Heading fix (radians) with its variance.
  bool correct_yaw(double yaw_rad, double variance, double gate = 1e9);
  /// Height fix (world z) with its variance.
  bool correct_z(double z_world, double variance, double gate = 1e9);

  double t_s() const { return t_s_; }
  const Mat3& R_world_body() const { return R_; }
  const Vec3& v_world() const { return v_; }
  const Vec3& p_world() const { return p_; }
  double yaw_rad() const { return yaw_of(R_); }
  /// Angular velocity (body frame) at the last propagation, biases removed.
  const Vec3& omega_body() const { return omega_body_; }
  const Vec3& gyro_bias() const { return bg_; }
  const Vec3& accel_bias() const { return ba_; }
  const Mat15& covariance() const { return P_; }

 private:
  template <int M>
  bool correct(const Eigen::Matrix<double, M, 1>& residual, const Eigen::Matrix<double, M, 15>& H,
               const Eigen::Matrix<double, M, M>& R, double gate);
  void inject(const Eigen::Matrix<double, 15, 1>& dx);

  InertialParams params_;
  bool initialized_ = false;
  double t_s_ = 0.0;
  Mat3 R_ = Mat3::Identity();
  Vec3 v_ = Vec3::Zero(), p_ = Vec3::Zero(), bg_ = Vec3::Zero(), ba_ = Vec3::Zero();
  Vec3 omega_body_ = Vec3::Zero();
  Mat15 P_ = Mat15::Identity();
};

}  // namespace dronument
