// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/estimation/inertial_navigator.hpp"

#include <cmath>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

constexpr double kGravity = 9.80665;
// Error-state blocks: attitude, velocity, position, gyro bias, accelerometer bias.
constexpr int kTheta = 0, kVel = 3, kPos = 6, kBg = 9, kBa = 12;

bool finite(const Vec3& v) {
  return v.allFinite();
}

}  // namespace

InertialNavigator::InertialNavigator(const InertialParams& params) : params_(params) {
  require(params.imu_count >= 1, "inertial navigator: imu_count must be at least 1");
  require(params.gyro_noise_density >= 0 && params.accel_noise_density >= 0 &&
              params.gyro_bias_walk >= 0 && params.accel_bias_walk >= 0,
          "inertial navigator: noise densities and bias walks must be >= 0");
  require(params.gravity_noise_mps2 > 0 && params.gravity_gate_mps2 >= 0,
          "inertial navigator: gravity_noise_mps2 must be > 0 and gravity_gate_mps2 >= 0");
}

void InertialNavigator::initialize(double t_s, const Vec3& accel_mps2, double yaw_rad,
                                   const Vec3& p_world, double sigma_p_m, double sigma_yaw_rad) {
  require(std::isfinite(t_s) && finite(accel_mps2) && std::isfinite(yaw_rad) && finite(p_world),
          "inertial navigator: initial time, specific force, heading and position must be finite");
  require(accel_mps2.norm() > 1.0,
          "inertial navigator: the initial specific force must show gravity (|f| > 1 m/s^2)");
  // Roll and pitch that turn the measured specific force into world up.
  const Vec3 up_body = accel_mps2.normalized();
  const Mat3 tilt = Eigen::Quaterniond::FromTwoVectors(up_body, Vec3::UnitZ()).toRotationMatrix();
  R_ = rot_z(yaw_rad - yaw_of(tilt)) * tilt;
  v_.setZero();
  p_ = p_world;
  bg_.setZero();
  ba_.setZero();
  omega_body_.setZero();
  P_.setZero();
  P_.block<3, 3>(kTheta, kTheta).diagonal() << 0.02 * 0.02, 0.02 * 0.02,
      sigma_yaw_rad * sigma_yaw_rad;
  P_.block<3, 3>(kVel, kVel).diagonal().setConstant(0.05 * 0.05);
  P_.block<3, 3>(kPos, kPos).diagonal().setConstant(sigma_p_m * sigma_p_m);
  P_.block<3, 3>(kBg, kBg).diagonal().setConstant(std::pow(params_.initial_gyro_bias_rps, 2));
  P_.block<3, 3>(kBa, kBa).diagonal().setConstant(std::pow(params_.initial_accel_bias_mps2, 2));
  t_s_ = t_s;
  initialized_ = true;
}

void InertialNavigator::reanchor(const Vec3& p_world, double yaw_rad, double sigma_p_m,
                                 double sigma_yaw_rad) {
  require(initialized_, "inertial navigator: initialize() before reanchor()");
  require(p_world.allFinite() && std::isfinite(yaw_rad) && sigma_p_m > 0 && sigma_yaw_rad > 0,
          "inertial navigator: reanchor needs a finite pose and positive sigmas");
  const Mat3 turn = rot_z(wrap_angle(yaw_rad - this->yaw_rad()));
  R_ = turn * R_;
  v_ = turn * v_;
  p_ = p_world;
  // The new frame's position and heading are as uncertain as the fix; their correlations go.
  P_.block<3, 15>(kPos, 0).setZero();
  P_.block<15, 3>(0, kPos).setZero();
  P_.block<3, 3>(kPos, kPos).diagonal().setConstant(sigma_p_m * sigma_p_m);
  const Vec3 z_body =
      R_.row(2).transpose();  // world z in the body frame: the heading direction of dtheta
  const Mat3 heading = z_body * z_body.transpose();
  P_.block<3, 3>(kTheta, kTheta) =
      (Mat3::Identity() - heading) * P_.block<3, 3>(kTheta, kTheta) * (Mat3::Identity() - heading) +
      heading * sigma_yaw_rad * sigma_yaw_rad;
  P_.block<3, 12>(kTheta, 3) = (Mat3::Identity() - heading) * P_.block<3, 12>(kTheta, 3);
  P_.block<12, 3>(3, kTheta) = P_.block<3, 12>(kTheta, 3).transpose();
}

void InertialNavigator::propagate(double t_s, const Vec3& gyro_rps, const Vec3& accel_mps2) {
  require(initialized_, "inertial navigator: initialize() before propagate()");
  require(std::isfinite(t_s) && finite(gyro_rps) && finite(accel_mps2),
          "inertial navigator: IMU time and readings must be finite");
  require(t_s >= t_s_, [&] {
    return "inertial navigator: time went backwards (" + std::to_string(t_s) + " s after " +
           std::to_string(t_s_) + " s)";
  });
  const double dt = t_s - t_s_;
  t_s_ = t_s;
  const Vec3 w = gyro_rps - bg_, f = accel_mps2 - ba_;
  omega_body_ = w;
  if (dt <= 0.0) return;
  // Nominal state.
  const Mat3 R0 = R_;
  const Vec3 a_world = R0 * f - Vec3(0, 0, kGravity);
  p_ += v_ * dt + 0.5 * a_world * dt * dt;
  v_ += a_world * dt;
  R_ = R0 * so3_exp(w * dt);
  // Error state: F = I + G with G = A dt, whose only non-zero rows are those of attitude,
  // velocity and position (the first nine): F P F^T = P + G P + (G P)^T + G P G^T in blocks.
  const Mat3 G_tt = -skew(w) * dt, G_vt = -R0 * skew(f) * dt, G_va = -R0 * dt;
  auto apply_G = [&](const auto& M) {  // G M for a 15-row M, as its nine non-zero rows
    Eigen::Matrix<double, 9, Eigen::Dynamic> out(9, M.cols());
    out.template middleRows<3>(kTheta) =
        G_tt * M.template middleRows<3>(kTheta) - dt * M.template middleRows<3>(kBg);
    out.template middleRows<3>(kVel) =
        G_vt * M.template middleRows<3>(kTheta) + G_va * M.template middleRows<3>(kBa);
    out.template middleRows<3>(kPos) = dt * M.template middleRows<3>(kVel);
    return out;
  };
  const Eigen::Matrix<double, 9, 15> GP = apply_G(P_);
  const Eigen::Matrix<double, 15, 9> PGt = GP.transpose();
  const Eigen::Matrix<double, 9, 9> GPGt = apply_G(PGt);
  const double n = params_.imu_count;
  Eigen::Matrix<double, 15, 1> q = Eigen::Matrix<double, 15, 1>::Zero();
  q.segment<3>(kTheta).setConstant(params_.gyro_noise_density * params_.gyro_noise_density / n *
                                   dt);
  q.segment<3>(kVel).setConstant(params_.accel_noise_density * params_.accel_noise_density / n *
                                 dt);
  q.segment<3>(kBg).setConstant(params_.gyro_bias_walk * params_.gyro_bias_walk / n * dt);
  q.segment<3>(kBa).setConstant(params_.accel_bias_walk * params_.accel_bias_walk / n * dt);
  P_.topRows<9>() += GP;
  P_.leftCols<9>() += PGt;
  P_.topLeftCorner<9, 9>() += GPGt;
  P_.diagonal() += q;
  // Gravity as the tilt reference while the vehicle is not accelerating: judged by the
  // acceleration the filter itself sees (a multirotor's specific force stays along its thrust,
  // so |f| alone cannot tell a tilted acceleration from hover).
  if ((R_ * f - Vec3(0, 0, kGravity)).norm() <= params_.gravity_gate_mps2) {
    const Vec3 h0 = R_.transpose() * Vec3(0, 0, kGravity);
    // Only the two directions across gravity: they tell the tilt. Along gravity the reading is
    // g plus any vertical acceleration, which the filter must not mistake for a bias.
    const Vec3 up = h0.normalized();
    const Vec3 b1 = up.cross(std::abs(up.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY()).normalized();
    const Vec3 b2 = up.cross(b1);
    Eigen::Matrix<double, 2, 3> B;
    B.row(0) = b1.transpose();
    B.row(1) = b2.transpose();
    Eigen::Matrix<double, 3, 15> H = Eigen::Matrix<double, 3, 15>::Zero();
    H.block<3, 3>(0, kTheta) = skew(h0);
    H.block<3, 3>(0, kBa) = Mat3::Identity();
    const Eigen::Matrix2d R =
        Eigen::Matrix2d::Identity() * params_.gravity_noise_mps2 * params_.gravity_noise_mps2;
    correct<2>(B * (accel_mps2 - (h0 + ba_)), B * H, R, 1e9);
  }
}

bool InertialNavigator::correct_position(const Vec3& p_world, const Mat3& covariance, double gate) {
  require(initialized_, "inertial navigator: initialize() before corrections");
  require(finite(p_world) && covariance.allFinite(),
          "inertial navigator: position fix must be finite");
  Eigen::Matrix<double, 3, 15> H = Eigen::Matrix<double, 3, 15>::Zero();
  H.block<3, 3>(0, kPos) = Mat3::Identity();
  return correct<3>(p_world - p_, H, covariance, gate);
}

bool InertialNavigator::correct_yaw(double yaw_rad, double variance, double gate) {
  require(initialized_, "inertial navigator: initialize() before corrections");
  require(std::isfinite(yaw_rad) && variance > 0,
          "inertial navigator: heading fix must be finite, variance > 0");
  Eigen::Matrix<double, 1, 15> H = Eigen::Matrix<double, 1, 15>::Zero();
  H.block<1, 3>(0, kTheta) = R_.row(2);  // world-z component of the body-frame attitude error
  Eigen::Matrix<double, 1, 1> r, R;
  r << wrap_angle(yaw_rad - this->yaw_rad());
  R << variance;
  return correct<1>(r, H, R, gate);
}

bool InertialNavigator::correct_z(double z_world, double variance, double gate) {
  require(initialized_, "inertial navigator: initialize() before corrections");
  require(std::isfinite(z_world) && variance > 0,
          "inertial navigator: height fix must be finite, variance > 0");
  Eigen::Matrix<double, 1, 15> H = Eigen::Matrix<double, 1, 15>::Zero();
  H(0, kPos + 2) = 1.0;
  Eigen::Matrix<double, 1, 1> r, R;
  r << z_world - p_.z();
  R << variance;
  return correct<1>(r, H, R, gate);
}

template <int M>
bool InertialNavigator::correct(const Eigen::Matrix<double, M, 1>& residual,
                                const Eigen::Matrix<double, M, 15>& H,
                                const Eigen::Matrix<double, M, M>& R, double gate) {
  const Eigen::Matrix<double, M, M> S = H * P_ * H.transpose() + R;
  Eigen::Matrix<double, M, M> S_inv;
  bool invertible = false;
  S.computeInverseWithCheck(S_inv, invertible);  // closed form for these small sizes
  if (!invertible) return false;
  if (residual.dot(S_inv * residual) > gate) return false;
  const Eigen::Matrix<double, 15, M> K = P_ * H.transpose() * S_inv;
  inject(K * residual);
  const Mat15 IKH = Mat15::Identity() - K * H;
  P_ = IKH * P_ * IKH.transpose() + K * R * K.transpose();  // Joseph form: stays symmetric positive
  return true;
}

void InertialNavigator::inject(const Eigen::Matrix<double, 15, 1>& dx) {
  R_ = R_ * so3_exp(dx.segment<3>(kTheta));
  v_ += dx.segment<3>(kVel);
  p_ += dx.segment<3>(kPos);
  bg_ += dx.segment<3>(kBg);
  ba_ += dx.segment<3>(kBa);
}

}  // namespace dronument
