// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/tracker/dual_active_set.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace dronument {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// A row is violated beyond this share of (1 + |bound|); a new row whose residual pivot falls below
// this share of its diagonal is linearly dependent on the active ones.
constexpr double kFeasibilityTolerance = 1e-10;
constexpr double kDependence = 1e-12;

double bound_of(double side, int row, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  return side > 0.0 ? upper[row] : lower[row];
}

}  // namespace

DualActiveSet::DualActiveSet(int variables, int rows)
    : n_(variables),
      m_(rows),
      L_(Eigen::MatrixXd::Zero(variables, variables)),
      work_(Eigen::VectorXd::Zero(variables)) {
  rows_.reserve(n_);
  sides_.reserve(n_);
  lambda_.reserve(n_);
}

void DualActiveSet::clear() {
  rows_.clear();
  sides_.clear();
  lambda_.clear();
}

void DualActiveSet::set_active_set(const std::vector<int>& rows, const std::vector<double>& sides) {
  clear();
  const size_t k = std::min(rows.size(), static_cast<size_t>(n_));
  rows_.assign(rows.begin(), rows.begin() + k);
  sides_.assign(sides.begin(), sides.begin() + k);
  lambda_.assign(k, 0.0);
}

double DualActiveSet::m_signed(const Eigen::MatrixXd& M, int a, int b) const {
  return sides_[a] * sides_[b] * M(rows_[a], rows_[b]);
}

void DualActiveSet::erase(int j) {
  rows_.erase(rows_.begin() + j);
  sides_.erase(sides_.begin() + j);
  lambda_.erase(lambda_.begin() + j);
}

// Rebuilds L row by row; a row dependent on the earlier ones is dropped.
void DualActiveSet::refactor(const Eigen::MatrixXd& M) {
  for (int j = 0; j < static_cast<int>(rows_.size());) {
    for (int i = 0; i < j; ++i) work_[i] = m_signed(M, i, j);
    L_.topLeftCorner(j, j).triangularView<Eigen::Lower>().solveInPlace(work_.head(j));
    const double diagonal = M(rows_[j], rows_[j]);
    const double pivot = diagonal - work_.head(j).squaredNorm();
    if (pivot <= kDependence * diagonal || j >= n_) {
      erase(j);
      continue;
    }
    L_.row(j).head(j) = work_.head(j).transpose();
    L_(j, j) = std::sqrt(pivot);
    ++j;
  }
}

// Multipliers of the previous active rows on the new data; rows with a negative multiplier (or an
// infinite bound now) leave until the rest is dual feasible.
void DualActiveSet::start_from_active_set(const Eigen::MatrixXd& M, const Eigen::VectorXd& lower,
                                          const Eigen::VectorXd& upper) {
  for (int j = static_cast<int>(rows_.size()) - 1; j >= 0; --j) {
    if (!std::isfinite(bound_of(sides_[j], rows_[j], lower, upper))) erase(j);
  }
  for (;;) {
    refactor(M);
    const int k = static_cast<int>(rows_.size());
    if (k == 0) return;
    Eigen::VectorXd rhs(k);
    for (int j = 0; j < k; ++j) {
      rhs[j] = sides_[j] * (c_unc_[rows_[j]] - bound_of(sides_[j], rows_[j], lower, upper));
    }
    const auto Lk = L_.topLeftCorner(k, k).triangularView<Eigen::Lower>();
    Lk.solveInPlace(rhs);
    Lk.transpose().solveInPlace(rhs);
    int worst = -1;
    for (int j = 0; j < k; ++j) {
      lambda_[j] = rhs[j];
      if (rhs[j] < 0.0 && (worst < 0 || rhs[j] < rhs[worst])) worst = j;
    }
    if (worst < 0) return;
    erase(worst);
  }
}

QpStatus DualActiveSet::add_violated_rows(const Eigen::MatrixXd& M, const Eigen::VectorXd& lower,
                                          const Eigen::VectorXd& upper, int max_iterations) {
  for (;;) {
    // Most violated row (Goldfarb-Idnani step 1).
    int p = -1;
    double side_p = 0.0, violation = 0.0;
    for (int i = 0; i < m_; ++i) {
      const double above = c_[i] - upper[i], below = lower[i] - c_[i];
      if (above > kFeasibilityTolerance * (1.0 + std::abs(upper[i])) && above > violation) {
        p = i, side_p = 1.0, violation = above;
      } else if (below > kFeasibilityTolerance * (1.0 + std::abs(lower[i])) && below > violation) {
        p = i, side_p = -1.0, violation = below;
      }
    }
    if (p < 0) return QpStatus::solved;
    double lambda_p = 0.0;
    for (;;) {
      if (++iterations_ > max_iterations) return QpStatus::max_iterations;
      const int k = static_cast<int>(rows_.size());
      for (int j = 0; j < k; ++j) work_[j] = sides_[j] * side_p * M(rows_[j], p);
      const auto Lk = L_.topLeftCorner(k, k).triangularView<Eigen::Lower>();
      const Eigen::VectorXd l = Lk.solve(work_.head(k));
      const Eigen::VectorXd r = Lk.transpose().solve(l);
      // Step 2: raising lambda_p by t lowers the violation by kappa t (full step) and each
      // active multiplier by r_j t (partial step when one reaches zero).
      const double kappa = M(p, p) - l.squaredNorm();
      const double full = (kappa > kDependence * M(p, p) && k < n_) ? violation / kappa : kInf;
      double partial = kInf;
      int blocking = -1;
      for (int j = 0; j < k; ++j) {
        if (r[j] > 0.0 && lambda_[j] / r[j] < partial) partial = lambda_[j] / r[j], blocking = j;
      }
      if (!std::isfinite(full) && blocking < 0) return QpStatus::infeasible;
      const double t = std::min(full, partial);
      c_.noalias() -= (t * side_p) * M.col(p);
      for (int j = 0; j < k; ++j) {
        c_.noalias() += (t * r[j] * sides_[j]) * M.col(rows_[j]);
        lambda_[j] -= t * r[j];
      }
      lambda_p += t;
      violation -= t * kappa;
      if (full <= partial) {
        L_.row(k).head(k) = l.transpose();
        L_(k, k) = std::sqrt(kappa);
        rows_.push_back(p);
        sides_.push_back(side_p);
        lambda_.push_back(lambda_p);
        break;
      }
      erase(blocking);
      refactor(M);
    }
  }
}

QpStatus DualActiveSet::solve(const HorizonModel::Mode& mode, const Eigen::VectorXd& f,
                              const Eigen::VectorXd& d, const Eigen::VectorXd& lower,
                              const Eigen::VectorXd& upper, bool warm, int max_iterations) {
  const Eigen::MatrixXd& M = mode.M;
  u_unc_.noalias() = -mode.H_inv * f;
  c_unc_ = d;
  c_unc_.noalias() -= mode.G.transpose() * f;  // C H^-1 (-f) + d
  iterations_ = 0;
  if (!warm) clear();
  start_from_active_set(M, lower, upper);
  c_ = c_unc_;
  for (size_t j = 0; j < rows_.size(); ++j) {
    c_.noalias() -= (lambda_[j] * sides_[j]) * M.col(rows_[j]);
  }
  const QpStatus status = add_violated_rows(M, lower, upper, max_iterations);
  u_ = u_unc_;
  for (size_t j = 0; j < rows_.size(); ++j) {
    u_.noalias() -= (lambda_[j] * sides_[j]) * mode.G.col(rows_[j]);
  }
  objective_ = 0.5 * u_.dot(mode.H * u_) + f.dot(u_);
  return status;
}

}  // namespace dronument
