// SPDX-License-Identifier: BSD-3-Clause
// The fused state estimate: a linear Kalman filter over (x, y, z, yaw) driven at IMU rate by
// the dead-reckoning increments (velocity and turn rate rotated by the attitude) and corrected
// by the global (MCL), local (ICP) and vertical estimates.
#pragma once

#include <Eigen/Core>

#include "dronument/estimation/odometry.hpp"

namespace dronument {

struct PoseFilterParams {
  double sigma_xy_m = 0.05;     ///< process noise, metres per sqrt(second), horizontal
  double sigma_z_m = 0.05;      ///< process noise, metres per sqrt(second), vertical
  double sigma_yaw_rad = 0.01;  ///< process noise, radians per sqrt(second)
  double xy_per_m = 0.02;       ///< process noise per metre travelled (dead-reckoning scale error)
};

class PoseFilter {
 public:
  explicit PoseFilter(const PoseFilterParams& params = {});

  void init(double t_s, const Pose4& pose, const Eigen::Matrix4d& covariance);
  void reset() { initialized_ = false; }
  bool initialized() const { return initialized_; }

  /// Moves the state by the odometry increment `delta` (given in the heading frame of the
  /// previous state) and advances the time to `t_s`.
  void predict(double t_s, const Pose4& delta);

  /// Squared Mahalanobis distance of a full pose measurement (yaw innovation wrapped).
  double mahalanobis2(const Pose4& z, const Eigen::Matrix4d& R) const;
  /// Corrections; each returns false (and leaves the state) when the squared Mahalanobis
  /// distance of the innovation exceeds `gate` or the inputs are not finite.
  bool update_pose(const Pose4& z, const Eigen::Matrix4d& R, double gate = 1e9);
  bool update_planar(const Eigen::Vector3d& xy_yaw, const Eigen::Matrix3d& R, double gate = 1e9);
  bool update_z(double z_m, double variance, double gate = 1e9);

  double t_s() const { return t_s_; }
  const Pose4& pose() const { return pose_; }
  const Eigen::Matrix4d& covariance() const { return P_; }

 private:
  template <int M>
  bool update(const Eigen::Matrix<double, M, 1>& innovation, const Eigen::Matrix<double, M, 4>& H,
              const Eigen::Matrix<double, M, M>& R, double gate);

  PoseFilterParams params_;
  bool initialized_ = false;
  double t_s_ = 0.0;
  Pose4 pose_;
  Eigen::Matrix4d P_ = Eigen::Matrix4d::Identity();
};

}  // namespace dronument
