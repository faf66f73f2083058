// SPDX-License-Identifier: BSD-3-Clause
// The condensed QP of one axis over the horizon: states as a linear function of the inputs.
#pragma once

#include <Eigen/Core>

#include "dronument/tracker/tracker_params.hpp"

namespace dronument {

using MatX = Eigen::MatrixXd;
using Vec4 = Eigen::Vector4d;
using Mat4 = Eigen::Matrix4d;

/// States of the integrator chain: position, velocity, acceleration, jerk.
constexpr int kChainOrder = 4;

/// Exact discretization of the chain over `dt_s` with snap held constant: x+ = A x + B u.
Mat4 chain_transition(double dt_s);
Vec4 chain_input(double dt_s);

/// Matrices of the condensed QP shared by every axis (the dynamics and weights are equal; only
/// the bounds and the data differ). Stacked states X = [x_1; ...; x_N] = Phi x_0 + Gamma U,
/// U = [u_0 ... u_{N-1}] (snap). Cost sum_k (x_k - r_k)' W (x_k - r_k) + w_s (dt_k / dt) u_k^2
/// = 1/2 U' H U + f' U + const, H = 2 (Gamma' W Gamma + w_s D), f = 2 Gamma' W (Phi x_0 - R),
/// D = diag(dt_k / dt): snap costs per unit of time (dt the long step). Weighting the short first
/// step like a long one makes the applied input lag the plan and the closed loop oscillate.
/// Constraint rows C U + d(x_0): velocity, acceleration and jerk of x_1..x_N (row 3 k + q - 1 for
/// derivative q of x_{k+1}), then snap u_k (row 3 N + k).
///
/// The soft QP adds one slack t_i >= 0 per velocity, acceleration and jerk row: variables
/// [U; t] (4N), cost + rho_1 sum t + rho_2 sum t^2, rows s r + t >= s lower (3N), s r - t <=
/// s upper (3N) with s = row_scale(),
/// t >= 0 (3N), snap (N, hard). The L1 term makes the penalty exact (Fletcher, "Practical Methods
/// of Optimization", 2nd ed., Sec. 12.3): once rho_1 exceeds the bound multipliers, the soft
/// optimum is the hard one whenever the hard QP is feasible; the quadratic term keeps the
/// Hessian positive definite for the dual method.
class HorizonModel {
 public:
  /// One cost mode: its Hessian and the range-space matrices of the dual active-set method.
  struct Mode {
    Vec4 weights;
    MatX H;
    MatX H_inv;
    MatX G;  ///< H^-1 C' (N x 4N)
    MatX M;  ///< C H^-1 C' (4N x 4N)
  };

  explicit HorizonModel(const TrackerParams& params);

  int steps() const { return steps_; }
  int rows() const { return 4 * steps_; }
  /// Step lengths and the times of x_1..x_N after the current time (seconds).
  const Eigen::VectorXd& step_lengths_s() const { return dt_s_; }
  const Eigen::VectorXd& times_s() const { return t_s_; }
  const MatX& Phi() const { return Phi_; }
  const MatX& Gamma() const { return Gamma_; }
  const MatX& C() const { return C_; }
  const Mode& mode(bool braking) const { return braking ? braking_ : normal_; }
  int soft_variables() const { return 4 * steps_; }
  int soft_rows() const { return 10 * steps_; }
  /// First row of the t >= 0 block in the soft QP.
  int slack_rows_begin() const { return 6 * steps_; }
  const MatX& C_soft() const { return C_soft_; }
  /// Scale of each velocity, acceleration and jerk row in the soft QP (slacks are in these units).
  const Eigen::VectorXd& row_scale() const { return row_scale_; }
  const Mode& soft_mode(bool braking) const { return braking ? soft_braking_ : soft_normal_; }
  /// Offsets d(x_0) of the constraint rows.
  Eigen::VectorXd row_offsets(const Vec4& x0) const;

 private:
  Mode make_mode(const Vec4& weights, double weight_snap) const;
  Mode make_soft_mode(const Mode& hard, double weight_quadratic) const;

  int steps_;
  Eigen::VectorXd dt_s_, t_s_, row_scale_;
  MatX Phi_, Gamma_, C_, C_soft_;
  Mode normal_, braking_, soft_normal_, soft_braking_;
};

}  // namespace dronument
