// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/tracker/mpc_tracker.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr const char* kAxisNames[kTrackerAxes] = {"x", "y", "z", "heading"};

void check_samples(const HorizonSamples& m, int steps, const std::string& name, bool optional) {
  if (optional && m.rows() == 0) return;
  require(m.rows() == steps, [&] {
    return "desired " + name + " has " + std::to_string(m.rows()) + " rows, the horizon has " +
           std::to_string(steps) + " steps";
  });
  require_finite(m, "desired " + name);
}

// The last `count` samples of a reference equal within rounding: it stands still.
bool stands_still(const Eigen::VectorXd& position, int count) {
  const auto tail = position.tail(count);
  const double span = tail.maxCoeff() - tail.minCoeff();
  return span <= 1e-9 * (1.0 + tail.cwiseAbs().maxCoeff());
}

}  // namespace

double wrap_angle(double a) {
  return a - 2.0 * M_PI * std::floor((a + M_PI) / (2.0 * M_PI));
}

MpcTracker::MpcTracker(const TrackerParams& params)
    : params_(params),
      model_(params),
      solvers_(kTrackerAxes, DualActiveSet(params.horizon_steps, 4 * params.horizon_steps)),
      soft_solvers_(kTrackerAxes, DualActiveSet(model_.soft_variables(), model_.soft_rows())) {
  // Cold start of the soft QP: every slack at its bound t = 0 (multiplier slack_weight_linear).
  for (int i = 0; i < 3 * model_.steps(); ++i) {
    slack_rows_.push_back(model_.slack_rows_begin() + i);
    slack_sides_.push_back(-1.0);
  }
}

void MpcTracker::reset(const TrackerState& state) {
  require_finite(state, "tracker state");
  state_ = state;
  state_(kHeadingAxis, 0) = wrap_angle(state_(kHeadingAxis, 0));
}

void MpcTracker::check(const DesiredHorizon& desired) const {
  const int n = model_.steps();
  check_samples(desired.position, n, "position", false);
  check_samples(desired.velocity, n, "velocity", true);
  check_samples(desired.acceleration, n, "acceleration", true);
  check_samples(desired.jerk, n, "jerk", true);
}

// Columns: position, velocity, acceleration, jerk of `axis` over the horizon. The heading is
// unwrapped to the branch nearest the virtual vehicle's, then along the horizon.
Eigen::Matrix<double, Eigen::Dynamic, kChainOrder> MpcTracker::axis_reference(
    const DesiredHorizon& desired, int axis) const {
  const int n = model_.steps();
  Eigen::Matrix<double, Eigen::Dynamic, kChainOrder> r =
      Eigen::Matrix<double, Eigen::Dynamic, kChainOrder>::Zero(n, kChainOrder);
  r.col(0) = desired.position.col(axis);
  if (desired.velocity.rows() > 0) r.col(1) = desired.velocity.col(axis);
  if (desired.acceleration.rows() > 0) r.col(2) = desired.acceleration.col(axis);
  if (desired.jerk.rows() > 0) r.col(3) = desired.jerk.col(axis);
  if (axis == kHeadingAxis) {
    const auto raw = desired.position.col(axis);
    r(0, 0) = state_(axis, 0) + wrap_angle(raw[0] - state_(axis, 0));
    for (int k = 1; k < n; ++k) r(k, 0) = r(k - 1, 0) + wrap_angle(raw[k] - raw[k - 1]);
  }
  return r;
}

// Boxes of the axis group. A bound the current state violates, or will violate one first step
// later whatever the input (its zero-snap value x1: the boxes hold at the samples only, so between
// two 0.2 s samples the state may pass a bound), is relaxed to that value over the first
// relaxed_steps.
void MpcTracker::build_bounds(int axis, AxisData& data) const {
  const int n = model_.steps();
  const AxisLimits& up = axis == kHeadingAxis ? params_.heading
                         : axis == 2          ? params_.ascending
                                              : params_.horizontal;
  const AxisLimits& down = axis == kHeadingAxis ? params_.heading
                           : axis == 2          ? params_.descending
                                                : params_.horizontal;
  const Vec4 hi(0.0, up.speed, up.acceleration, up.jerk);
  const Vec4 lo(0.0, -down.speed, -down.acceleration, -down.jerk);
  const Vec4 next_hi(0.0, 0.5 * up.acceleration, 0.5 * up.jerk, 0.5 * up.snap);
  const Vec4 x0 = state_.row(axis).transpose();
  const Vec4 x1 = chain_transition(model_.step_lengths_s()[0]) * x0;
  data.lower.resize(4 * n);
  data.upper.resize(4 * n);
  for (int q = 1; q < kChainOrder; ++q) {
    const double hi_relaxed = std::max(x0[q], x1[q]) > hi[q] ? std::max(x0[q], x1[q]) : -kInf;
    const double lo_relaxed = std::min(x0[q], x1[q]) < lo[q] ? std::min(x0[q], x1[q]) : kInf;
    for (int k = 0; k < n; ++k) {
      const bool relaxed = k < params_.relaxed_steps;
      // The relaxed bound closes in at the next derivative's limit, so the state must turn back.
      const double closing = next_hi[q] * model_.times_s()[k];
      data.upper[3 * k + q - 1] = relaxed ? std::max(hi_relaxed - closing, hi[q]) : hi[q];
      data.lower[3 * k + q - 1] = relaxed ? std::min(lo_relaxed + closing, lo[q]) : lo[q];
    }
  }
  data.upper.tail(n).setConstant(up.snap);
  data.lower.tail(n).setConstant(-down.snap);
}

// The soft QP of HorizonModel on the data of the hard one.
void MpcTracker::build_soft_qp(AxisData& data) const {
  const int n = model_.steps(), s = 3 * n;
  data.soft_f.resize(model_.soft_variables());
  data.soft_f << data.f, Eigen::VectorXd::Constant(s, params_.slack_weight_linear);
  data.soft_d.resize(model_.soft_rows());
  const Eigen::VectorXd& scale = model_.row_scale();
  const Eigen::VectorXd d = scale.cwiseProduct(data.d.head(s));
  data.soft_d << d, d, Eigen::VectorXd::Zero(s), data.d.tail(n);
  data.soft_lower.resize(model_.soft_rows());
  data.soft_upper.resize(model_.soft_rows());
  data.soft_lower << scale.cwiseProduct(data.lower.head(s)), Eigen::VectorXd::Constant(s, -kInf),
      Eigen::VectorXd::Zero(s), data.lower.tail(n);
  data.soft_upper << Eigen::VectorXd::Constant(s, kInf), scale.cwiseProduct(data.upper.head(s)),
      Eigen::VectorXd::Constant(s, kInf), data.upper.tail(n);
}

// Warm from the last soft active set when the last update was soft too, else from all slacks at
// zero. Always feasible (zero snap with large enough slacks meets every row), so only the
// iteration cap can stop it: `softened` or `max_iterations`.
QpStatus MpcTracker::solve_soft(int axis, int& iterations) {
  AxisData& data = data_[axis];
  DualActiveSet& soft = soft_solvers_[axis];
  if (!(params_.warm_start && data.soft_before)) soft.set_active_set(slack_rows_, slack_sides_);
  const QpStatus status =
      soft.solve(model_.soft_mode(data.braking), data.soft_f, data.soft_d, data.soft_lower,
                 data.soft_upper, true, params_.max_iterations + 10 * model_.soft_rows());
  iterations += soft.iterations();
  data.soft_before = status == QpStatus::solved;
  return status == QpStatus::solved ? QpStatus::softened : QpStatus::max_iterations;
}

void MpcTracker::solve_axis(int axis, const DesiredHorizon& desired, TrackerOutput& out) {
  const int n = model_.steps();
  AxisData& data = data_[axis];
  const auto r = axis_reference(desired, axis);
  data.braking = stands_still(r.col(0), params_.braking_samples);
  const HorizonModel::Mode& mode = model_.mode(data.braking);
  const Vec4 x0 = state_.row(axis).transpose();
  // f = 2 Gamma' W (Phi x0 - R)
  Eigen::VectorXd e = model_.Phi() * x0;
  for (int k = 0; k < n; ++k) {
    e.segment<kChainOrder>(kChainOrder * k) -= r.row(k).transpose();
    e.segment<kChainOrder>(kChainOrder * k).array() *= mode.weights.array();
  }
  data.f.noalias() = 2.0 * model_.Gamma().transpose() * e;
  if (params_.snap_feedforward && n > 1) {
    // Desired snap over step k from the jerk samples at the step's ends (the first step takes
    // the second's); the snap cost's weight per step is weight_snap * dt_k / dt_N.
    const Eigen::VectorXd& dt = model_.step_lengths_s();
    for (int k = 0; k < n; ++k) {
      const int j = std::max(k, 1);
      const double u_desired = (r(j, 3) - r(j - 1, 3)) / dt[j];
      data.f[k] -= 2.0 * params_.weight_snap * dt[k] / dt[n - 1] * u_desired;
    }
  }
  data.d = model_.row_offsets(x0);
  build_bounds(axis, data);

  DualActiveSet& solver = solvers_[axis];
  const auto start = std::chrono::steady_clock::now();
  const bool warm = params_.warm_start && data.solved_before;
  QpStatus status =
      solver.solve(mode, data.f, data.d, data.lower, data.upper, warm, params_.max_iterations);
  int iterations = solver.iterations();
  data.solved_before = status == QpStatus::solved;
  data.softened = status != QpStatus::solved;
  if (data.softened) {
    build_soft_qp(data);
    status = solve_soft(axis, iterations);
  }
  out.solve_time_s[axis] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  out.status[axis] = status;
  out.iterations[axis] = iterations;
  out.braking[axis] = data.braking;

  const Eigen::VectorXd U =
      data.softened ? soft_solvers_[axis].solution().head(n) : solver.solution();
  const Eigen::VectorXd X = model_.Phi() * x0 + model_.Gamma() * U;
  for (int k = 0; k < n; ++k) {
    out.horizon.block<1, kChainOrder>(k, kChainOrder * axis) =
        X.segment<kChainOrder>(kChainOrder * k).transpose();
  }
  // Snap saturated with the solver's tolerance before it drives the virtual vehicle.
  const double tolerance = 1.0 + params_.snap_tolerance;
  const double u0 = std::clamp(U[0], tolerance * data.lower[3 * n], tolerance * data.upper[3 * n]);
  const double dt = model_.step_lengths_s()[0];
  state_.row(axis) = (chain_transition(dt) * x0 + chain_input(dt) * u0).transpose();
}

TrackerOutput MpcTracker::update(double t_s, const DesiredHorizon& desired) {
  require(std::isfinite(t_s), "t_s must be finite");
  check(desired);
  TrackerOutput out;
  out.t_s = t_s;
  out.horizon.resize(model_.steps(), kTrackerAxes * kChainOrder);
  for (int axis = 0; axis < kTrackerAxes; ++axis) solve_axis(axis, desired, out);
  state_(kHeadingAxis, 0) = wrap_angle(state_(kHeadingAxis, 0));
  out.reference = state_;
  return out;
}

TrackerOutput MpcTracker::update(double t_s, const DesiredHorizon& desired,
                                 const TrackerState& state) {
  reset(state);
  return update(t_s, desired);
}

TrackerOutput MpcTracker::update(double t_s, const ReferenceFunction& reference) {
  require(std::isfinite(t_s), "t_s must be finite");
  require(static_cast<bool>(reference), "reference must be a callable");
  DesiredHorizon desired;
  desired.position.resize(model_.steps(), kTrackerAxes);
  for (int k = 0; k < model_.steps(); ++k) {
    desired.position.row(k) = reference(t_s + model_.times_s()[k]).transpose();
  }
  return update(t_s, desired);
}

AxisQp MpcTracker::axis_qp(int axis) const {
  require(axis >= 0 && axis < kTrackerAxes, "axis must be 0 (x), 1 (y), 2 (z) or 3 (heading)");
  const AxisData& data = data_[axis];
  require(data.f.size() > 0, [&] {
    return std::string("no QP for axis ") + kAxisNames[axis] + " yet: call update() first";
  });
  AxisQp qp;
  qp.softened = data.softened;
  const DualActiveSet& solver = data.softened ? soft_solvers_[axis] : solvers_[axis];
  if (data.softened) {
    qp.H = model_.soft_mode(data.braking).H;
    qp.f = data.soft_f;
    qp.A = model_.C_soft();
    qp.lower = data.soft_lower - data.soft_d;
    qp.upper = data.soft_upper - data.soft_d;
  } else {
    qp.H = model_.mode(data.braking).H;
    qp.f = data.f;
    qp.A = model_.C();
    qp.lower = data.lower - data.d;
    qp.upper = data.upper - data.d;
  }
  qp.solution = solver.solution();
  qp.objective = solver.objective();
  return qp;
}

}  // namespace dronument
