// SPDX-License-Identifier: BSD-3-Clause
// A dual active-set QP solver for the condensed horizon QP, warm-started from the last active set.
#pragma once

#include <vector>

#include <Eigen/Core>

#include "dronument/tracker/horizon_model.hpp"

namespace dronument {

/// Outcome of a QP solve. `solved`: every bound met; `softened`: the bounds could not all be met
/// and the tracker solved the soft QP instead (the least exact-penalty excess over the velocity,
/// acceleration and jerk boxes, snap kept hard); `max_iterations`: the iteration cap was hit
/// before optimality; `infeasible`: no input meets every bound (the solver's report on a hard QP).
enum class QpStatus { solved, softened, max_iterations, infeasible };

/// Goldfarb and Idnani (1983), "A numerically stable dual method for solving strictly convex
/// quadratic programs", in the range space of a fixed Hessian: with H^-1, G = H^-1 C' and
/// M = C H^-1 C' precomputed (HorizonModel::Mode), every iteration works on the active rows of M
/// only (an appended Cholesky row per added constraint, a refactorization per dropped one) and
/// updates the row values C U + d in O(rows * active). Solves
///   min 1/2 U' H U + f' U  subject to  lower <= C U + d <= upper
/// (infinite bounds allowed). A warm start begins from the previous active set (each row with its
/// side), keeping the rows whose multipliers stay non-negative: a dual-feasible start, so the
/// method converges to the same optimum as from cold.
class DualActiveSet {
 public:
  DualActiveSet(int variables, int rows);

  QpStatus solve(const HorizonModel::Mode& mode, const Eigen::VectorXd& f, const Eigen::VectorXd& d,
                 const Eigen::VectorXd& lower, const Eigen::VectorXd& upper, bool warm,
                 int max_iterations);

  const Eigen::VectorXd& solution() const { return u_; }
  /// Row values C U + d at the solution.
  const Eigen::VectorXd& row_values() const { return c_; }
  /// 1/2 U' H U + f' U at the solution.
  double objective() const { return objective_; }
  int iterations() const { return iterations_; }
  /// Active rows and their sides (+1 upper bound, -1 lower bound) and multipliers (>= 0).
  const std::vector<int>& active_rows() const { return rows_; }
  const std::vector<double>& active_sides() const { return sides_; }
  const std::vector<double>& multipliers() const { return lambda_; }
  void clear();
  /// Replaces the active set (rows and sides) used by the next warm solve; the multipliers are
  /// recomputed there and rows with negative ones dropped.
  void set_active_set(const std::vector<int>& rows, const std::vector<double>& sides);

 private:
  double m_signed(const Eigen::MatrixXd& M, int a, int b) const;
  void refactor(const Eigen::MatrixXd& M);
  void start_from_active_set(const Eigen::MatrixXd& M, const Eigen::VectorXd& lower,
                             const Eigen::VectorXd& upper);
  QpStatus add_violated_rows(const Eigen::MatrixXd& M, const Eigen::VectorXd& lower,
                             const Eigen::VectorXd& upper, int max_iterations);
  void erase(int j);

  int n_, m_;
  std::vector<int> rows_;
  std::vector<double> sides_, lambda_;
  Eigen::MatrixXd L_;  ///< Cholesky factor of the signed active block of M
  Eigen::VectorXd u_, u_unc_, c_, c_unc_, work_;
  double objective_ = 0.0;
  int iterations_ = 0;
};

}  // namespace dronument
