// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/tracker/horizon_model.hpp"

#include <Eigen/Cholesky>

namespace dronument {

Mat4 chain_transition(double dt) {
  Mat4 A;
  A << 1.0, dt, dt * dt / 2.0, dt * dt * dt / 6.0,  //
      0.0, 1.0, dt, dt * dt / 2.0,                  //
      0.0, 0.0, 1.0, dt,                            //
      0.0, 0.0, 0.0, 1.0;
  return A;
}

Vec4 chain_input(double dt) {
  return {dt * dt * dt * dt / 24.0, dt * dt * dt / 6.0, dt * dt / 2.0, dt};
}

HorizonModel::HorizonModel(const TrackerParams& p) : steps_(p.horizon_steps) {
  validate(p);
  const int n = steps_;
  dt_s_ = Eigen::VectorXd::Constant(n, p.horizon_step_s);
  dt_s_[0] = p.control_period_s;
  t_s_.resize(n);
  Phi_.setZero(kChainOrder * n, kChainOrder);
  Gamma_.setZero(kChainOrder * n, n);
  Mat4 Phi_k = Mat4::Identity();
  double t = 0.0;
  for (int k = 0; k < n; ++k) {
    const Mat4 A = chain_transition(dt_s_[k]);
    t += dt_s_[k];
    t_s_[k] = t;
    Phi_k = A * Phi_k;
    Phi_.middleRows<kChainOrder>(kChainOrder * k) = Phi_k;
    // x_{k+1} = A x_k + B u_k: earlier inputs propagate through A, u_k enters through B.
    if (k > 0) {
      Gamma_.block(kChainOrder * k, 0, kChainOrder, k) =
          A * Gamma_.block(kChainOrder * (k - 1), 0, kChainOrder, k);
    }
    Gamma_.block<kChainOrder, 1>(kChainOrder * k, k) = chain_input(dt_s_[k]);
  }
  C_.setZero(rows(), n);
  for (int k = 0; k < n; ++k) {
    for (int q = 1; q < kChainOrder; ++q) C_.row(3 * k + q - 1) = Gamma_.row(kChainOrder * k + q);
    C_(3 * n + k, k) = 1.0;
  }
  const Vec4 w(p.weight_position, p.weight_velocity, p.weight_acceleration, p.weight_jerk);
  Vec4 w_braking = w;
  w_braking[1] = p.braking_weight_velocity;
  normal_ = make_mode(w, p.weight_snap);
  braking_ = make_mode(w_braking, p.weight_snap);
  // Soft rows: [S C_s I], [S C_s -I], [0 I], [C_u 0] with C_s the state rows, C_u the snap rows
  // and S scaling each state row to a unit diagonal of C H^-1 C' (their authority spans nine
  // decades: the first step barely moves the velocity), so one slack weight fits every row.
  const int s = 3 * n;
  row_scale_ = normal_.M.diagonal().head(s).cwiseSqrt().cwiseInverse();
  const MatX C_scaled = row_scale_.asDiagonal() * C_.topRows(s);
  C_soft_.setZero(soft_rows(), soft_variables());
  C_soft_.block(0, 0, s, n) = C_scaled;
  C_soft_.block(0, n, s, s).setIdentity();
  C_soft_.block(s, 0, s, n) = C_scaled;
  C_soft_.block(s, n, s, s) = -MatX::Identity(s, s);
  C_soft_.block(2 * s, n, s, s).setIdentity();
  C_soft_.block(3 * s, 0, n, n) = C_.bottomRows(n);
  soft_normal_ = make_soft_mode(normal_, p.slack_weight_quadratic);
  soft_braking_ = make_soft_mode(braking_, p.slack_weight_quadratic);
}

HorizonModel::Mode HorizonModel::make_soft_mode(const Mode& hard, double weight_quadratic) const {
  const int n = steps_, v = soft_variables();
  Mode m;
  m.weights = hard.weights;
  m.H = MatX::Zero(v, v);
  m.H.topLeftCorner(n, n) = hard.H;
  m.H.bottomRightCorner(v - n, v - n).diagonal().setConstant(2.0 * weight_quadratic);
  m.H_inv = MatX::Zero(v, v);
  m.H_inv.topLeftCorner(n, n) = hard.H_inv;
  m.H_inv.bottomRightCorner(v - n, v - n).diagonal().setConstant(0.5 / weight_quadratic);
  m.G = m.H_inv * C_soft_.transpose();
  m.M = C_soft_ * m.G;
  m.M = 0.5 * (m.M + m.M.transpose()).eval();
  return m;
}

HorizonModel::Mode HorizonModel::make_mode(const Vec4& weights, double weight_snap) const {
  Mode m;
  m.weights = weights;
  const Eigen::VectorXd W = weights.replicate(steps_, 1);
  m.H = 2.0 * (Gamma_.transpose() * W.asDiagonal() * Gamma_);
  // Snap cost per unit of time: u_k holds for dt_k, so the short first step costs dt_0 / dt.
  m.H.diagonal().array() += 2.0 * weight_snap * dt_s_.array() / dt_s_[steps_ - 1];
  const Eigen::LDLT<MatX> ldlt(m.H);
  m.H_inv = ldlt.solve(MatX::Identity(steps_, steps_));
  m.H_inv = 0.5 * (m.H_inv + m.H_inv.transpose()).eval();
  m.G = ldlt.solve(C_.transpose());
  m.M = C_ * m.G;
  m.M = 0.5 * (m.M + m.M.transpose()).eval();
  return m;
}

Eigen::VectorXd HorizonModel::row_offsets(const Vec4& x0) const {
  Eigen::VectorXd d = Eigen::VectorXd::Zero(rows());
  for (int k = 0; k < steps_; ++k) {
    const Vec4 free = Phi_.middleRows<kChainOrder>(kChainOrder * k) * x0;
    d.segment<3>(3 * k) = free.tail<3>();
  }
  return d;
}

}  // namespace dronument
