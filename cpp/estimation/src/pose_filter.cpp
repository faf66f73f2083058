// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/estimation/pose_filter.hpp"

#include <Eigen/Cholesky>
#include <cmath>

#include "dronument/core/check.hpp"

namespace dronument {

PoseFilter::PoseFilter(const PoseFilterParams& params) : params_(params) {
  require(params.sigma_xy_m >= 0 && params.sigma_z_m >= 0 && params.sigma_yaw_rad >= 0 &&
              params.xy_per_m >= 0,
          "fusion settings: process noises must be >= 0");
}

void PoseFilter::init(double t_s, const Pose4& pose, const Eigen::Matrix4d& covariance) {
  require(
      std::isfinite(t_s) && pose.p.allFinite() && std::isfinite(pose.yaw) && covariance.allFinite(),
      "pose filter: the initial state must be finite");
  t_s_ = t_s;
  pose_ = pose;
  P_ = 0.5 * (covariance + covariance.transpose());
  initialized_ = true;
}

void PoseFilter::predict(double t_s, const Pose4& delta) {
  if (!initialized_) return;
  const double dt = std::max(0.0, t_s - t_s_);
  t_s_ = std::max(t_s, t_s_);
  if (!delta.p.allFinite() || !std::isfinite(delta.yaw))
    return;  // an invalid increment: hold the state
  const double c = std::cos(pose_.yaw), s = std::sin(pose_.yaw);
  const Vec3 dp(c * delta.p.x() - s * delta.p.y(), s * delta.p.x() + c * delta.p.y(), delta.p.z());
  Eigen::Matrix4d F = Eigen::Matrix4d::Identity();
  F(0, 3) = -dp.y();
  F(1, 3) = dp.x();
  pose_.p += dp;
  pose_.yaw = wrap_angle(pose_.yaw + delta.yaw);
  const double travel = dp.head<2>().norm();
  Eigen::Vector4d q(params_.sigma_xy_m * params_.sigma_xy_m * dt,
                    params_.sigma_xy_m * params_.sigma_xy_m * dt,
                    params_.sigma_z_m * params_.sigma_z_m * dt,
                    params_.sigma_yaw_rad * params_.sigma_yaw_rad * dt);
  q.head<2>().array() += std::pow(params_.xy_per_m * travel, 2);
  P_ = F * P_ * F.transpose();
  P_.diagonal() += q;
}

template <int M>
bool PoseFilter::update(const Eigen::Matrix<double, M, 1>& innovation,
                        const Eigen::Matrix<double, M, 4>& H, const Eigen::Matrix<double, M, M>& R,
                        double gate) {
  if (!initialized_ || !innovation.allFinite() || !R.allFinite()) return false;
  const Eigen::Matrix<double, M, M> S = H * P_ * H.transpose() + R;
  const Eigen::LDLT<Eigen::Matrix<double, M, M>> ldlt(S);
  if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().array() > 0).all()) return false;
  if (innovation.dot(ldlt.solve(innovation)) > gate) return false;
  const Eigen::Matrix<double, 4, M> K = ldlt.solve(H * P_).transpose();
  const Eigen::Vector4d dx = K * innovation;
  const Eigen::Matrix4d I_KH = Eigen::Matrix4d::Identity() - K * H;
  P_ = I_KH * P_ * I_KH.transpose() + K * R * K.transpose();  // Joseph form
  P_ = 0.5 * (P_ + P_.transpose());
  pose_.p += dx.head<3>();
  pose_.yaw = wrap_angle(pose_.yaw + dx[3]);
  return true;
}

double PoseFilter::mahalanobis2(const Pose4& z, const Eigen::Matrix4d& R) const {
  Eigen::Vector4d v;
  v << z.p - pose_.p, wrap_angle(z.yaw - pose_.yaw);
  const Eigen::Matrix4d S = P_ + R;
  return v.dot(S.ldlt().solve(v));
}

bool PoseFilter::update_pose(const Pose4& z, const Eigen::Matrix4d& R, double gate) {
  Eigen::Vector4d v;
  v << z.p - pose_.p, wrap_angle(z.yaw - pose_.yaw);
  return update<4>(v, Eigen::Matrix4d::Identity(), R, gate);
}

bool PoseFilter::update_planar(const Eigen::Vector3d& xy_yaw, const Eigen::Matrix3d& R,
                               double gate) {
  Eigen::Matrix<double, 3, 4> H = Eigen::Matrix<double, 3, 4>::Zero();
  H(0, 0) = H(1, 1) = H(2, 3) = 1.0;
  const Eigen::Vector3d v(xy_yaw.x() - pose_.p.x(), xy_yaw.y() - pose_.p.y(),
                          wrap_angle(xy_yaw.z() - pose_.yaw));
  return update<3>(v, H, R, gate);
}

bool PoseFilter::update_z(double z_m, double variance, double gate) {
  Eigen::Matrix<double, 1, 4> H = Eigen::Matrix<double, 1, 4>::Zero();
  H(0, 2) = 1.0;
  return update<1>(Eigen::Matrix<double, 1, 1>(z_m - pose_.p.z()), H,
                   Eigen::Matrix<double, 1, 1>(variance), gate);
}

}  // namespace dronument
