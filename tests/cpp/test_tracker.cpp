// SPDX-License-Identifier: BSD-3-Clause
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <gtest/gtest.h>
#include <Eigen/Cholesky>
#include <Eigen/Dense>

#include "dronument/tracker/dual_active_set.hpp"
#include "dronument/tracker/mpc_tracker.hpp"

using namespace dronument;

namespace {

DesiredHorizon waypoint(const MpcTracker& tracker, const Vec4& goal) {
  DesiredHorizon d;
  d.position = goal.transpose().replicate(tracker.horizon_times_s().size(), 1);
  return d;
}

// Largest excess of any predicted state over its box (relaxed bounds not considered).
double worst_excess(const TrackerOutput& out, const TrackerParams& p) {
  double worst = -std::numeric_limits<double>::infinity();
  for (int axis = 0; axis < kTrackerAxes; ++axis) {
    const AxisLimits& up = axis == 3 ? p.heading : axis == 2 ? p.ascending : p.horizontal;
    const AxisLimits& down = axis == 3 ? p.heading : axis == 2 ? p.descending : p.horizontal;
    const double hi[] = {up.speed, up.acceleration, up.jerk};
    const double lo[] = {down.speed, down.acceleration, down.jerk};
    for (Eigen::Index k = 0; k < out.horizon.rows(); ++k) {
      for (int q = 1; q < kChainOrder; ++q) {
        const double v = out.horizon(k, 4 * axis + q);
        worst = std::max({worst, v - hi[q - 1], -v - lo[q - 1]});
      }
    }
  }
  return worst;
}

struct FlightStats {
  double worst_excess = -std::numeric_limits<double>::infinity();
  int softened = 0;
};

// Flies to `goal` for `seconds` at the control rate; every QP is solved (hard or soft), and the
// worst excess of any horizon over the boxes and the count of softened QPs are recorded.
TrackerOutput fly(MpcTracker& tracker, const Vec4& goal, double seconds, FlightStats* stats) {
  const DesiredHorizon d = waypoint(tracker, goal);
  TrackerOutput out;
  const int steps = static_cast<int>(std::lround(seconds / tracker.params().control_period_s));
  for (int i = 0; i < steps; ++i) {
    out = tracker.update(i * tracker.params().control_period_s, d);
    for (int a = 0; a < kTrackerAxes; ++a) {
      EXPECT_TRUE(out.status[a] == QpStatus::solved || out.status[a] == QpStatus::softened);
      stats->softened += out.status[a] == QpStatus::softened;
    }
    stats->worst_excess = std::max(stats->worst_excess, worst_excess(out, tracker.params()));
  }
  return out;
}

}  // namespace

TEST(Tracker, PositionStepIsReachedWithinEveryBound) {
  MpcTracker tracker;
  FlightStats stats;
  const Vec4 goal(3.0, -2.0, 1.5, 0.5);
  const TrackerOutput out = fly(tracker, goal, 12.0, &stats);
  // The boxes hold at the horizon samples only: between two 0.2 s samples the virtual state can
  // pass a bound, and once the grid moves onto it the soft QP flies the least excess. Measured:
  // 0.0037 (acceleration, m/s^2) at most, in 30 of 4800 QPs; asserted with a small margin.
  EXPECT_LE(stats.worst_excess, 0.005);
  EXPECT_LE(stats.softened, 60);
  for (int a = 0; a < kTrackerAxes; ++a) {
    EXPECT_NEAR(out.reference(a, 0), goal[a], 1e-3) << "axis " << a;
    EXPECT_NEAR(out.reference(a, 1), 0.0, 1e-3) << "axis " << a;
  }
  EXPECT_TRUE(out.braking[0]);
}

TEST(Tracker, AscendingAndDescendingLimitsDiffer) {
  TrackerParams p;
  p.ascending.speed = 2.0;
  p.descending.speed = 0.5;
  MpcTracker tracker(p);
  double fastest_up = 0.0, fastest_down = 0.0;
  FlightStats stats;
  const int steps = 1200;
  for (const double goal_z : {8.0, 0.0}) {
    const DesiredHorizon d = waypoint(tracker, Vec4(0.0, 0.0, goal_z, 0.0));
    for (int i = 0; i < steps; ++i) {
      const TrackerOutput out = tracker.update(0.01 * i, d);
      fastest_up = std::max(fastest_up, out.reference(2, 1));
      fastest_down = std::min(fastest_down, out.reference(2, 1));
      stats.worst_excess = std::max(stats.worst_excess, worst_excess(out, p));
      stats.softened += out.status[2] == QpStatus::softened;
    }
  }
  // Measured: the acceleration passes its 1 m/s^2 bound by 0.045 at most, between samples (see
  // PositionStepIsReachedWithinEveryBound); asserted with a small margin.
  EXPECT_LE(stats.worst_excess, 0.05);
  EXPECT_NEAR(fastest_up, 2.0, 0.02);
  EXPECT_NEAR(fastest_down, -0.5, 0.01);
}

TEST(Tracker, HeadingTurnsTheShortWayAndWraps) {
  MpcTracker tracker;
  TrackerState s = TrackerState::Zero();
  s(kHeadingAxis, 0) = 3.0;
  tracker.reset(s);
  const DesiredHorizon d = waypoint(tracker, Vec4(0.0, 0.0, 0.0, -3.0));
  double lowest_rate = 0.0;
  TrackerOutput out;
  for (int i = 0; i < 1000; ++i) {
    out = tracker.update(0.01 * i, d);
    lowest_rate = std::min(lowest_rate, out.reference(kHeadingAxis, 1));
    ASSERT_GE(out.reference(kHeadingAxis, 0), -M_PI);
    ASSERT_LT(out.reference(kHeadingAxis, 0), M_PI);
  }
  // 3.0 -> -3.0 through +pi is 0.28 rad; the long way would be 6 rad at up to -1 rad/s. The turn
  // overshoots by ~2 mrad and comes back at -0.020 rad/s at most (measured).
  EXPECT_GE(lowest_rate, -0.03);
  EXPECT_NEAR(out.reference(kHeadingAxis, 0), -3.0, 1e-3);
}

TEST(Tracker, WarmStartGivesTheColdSolution) {
  // Each QP the warm-started tracker solved is solved again from cold on the same data. Both stop
  // when no row is violated beyond 1e-10 (1 + |bound|), so the optima agree to that order.
  MpcTracker warm;
  const HorizonModel model(warm.params());
  int warm_iterations = 0, cold_iterations = 0;
  double worst_objective = 0.0, worst_solution = 0.0;
  const Vec4 goals[] = {{4.0, 1.0, 2.0, 1.0}, {-1.0, 3.0, 0.5, -2.5}};
  int i = 0;
  for (const Vec4& goal : goals) {
    const DesiredHorizon d = waypoint(warm, goal);
    for (int step = 0; step < 500; ++step, ++i) {
      const TrackerOutput out = warm.update(0.01 * i, d);
      for (int axis = 0; axis < kTrackerAxes; ++axis) {
        const AxisQp qp = warm.axis_qp(axis);
        const HorizonModel::Mode& mode =
            qp.softened ? model.soft_mode(out.braking[axis]) : model.mode(out.braking[axis]);
        DualActiveSet cold(static_cast<int>(qp.H.rows()), static_cast<int>(qp.A.rows()));
        ASSERT_EQ(cold.solve(mode, qp.f, Eigen::VectorXd::Zero(qp.A.rows()), qp.lower, qp.upper,
                             false, 10000),
                  QpStatus::solved)
            << "step " << i << " axis " << axis;
        worst_objective = std::max(worst_objective, std::abs(qp.objective - cold.objective()) /
                                                        (1.0 + std::abs(cold.objective())));
        worst_solution = std::max(worst_solution, (qp.solution - cold.solution()).norm() /
                                                      (1.0 + cold.solution().norm()));
        warm_iterations += out.iterations[axis];
        cold_iterations += cold.iterations();
      }
    }
  }
  // Measured: 4.4e-9 (objective) and 1.2e-9 (solution), relative.
  EXPECT_LE(worst_objective, 1e-8);
  EXPECT_LE(worst_solution, 1e-8);
  EXPECT_LT(warm_iterations, cold_iterations / 3);
}

TEST(Tracker, TighterConstraintsApplyOnceTheStateMeetsThem) {
  MpcTracker tracker;
  TrackerState s = TrackerState::Zero();
  s(0, 1) = 1.6;  // 1.6 m/s along x, the limit is 1 m/s
  tracker.reset(s);
  const DesiredHorizon d = waypoint(tracker, Vec4(20.0, 0.0, 0.0, 0.0));
  bool met = false;
  double worst = -1.0, slowest_cruise = 2.0, fastest_cruise = 0.0;
  for (int i = 0; i < 400; ++i) {
    const TrackerOutput out = tracker.update(0.01 * i, d);
    ASSERT_NE(out.status[0], QpStatus::max_iterations) << "step " << i;
    const double v0 = tracker.state()(0, 1);
    const int relaxed = tracker.params().relaxed_steps;
    for (Eigen::Index k = 0; k < out.horizon.rows(); ++k) {
      const double bound = (k < relaxed && !met) ? 1.6 : 1.0;
      worst = std::max(worst, out.horizon(k, 1) - bound);
    }
    if (v0 <= 1.0) met = true;
    if (i >= 360) {  // back at the bound after braking from 1.6 m/s (measured: at step ~358)
      slowest_cruise = std::min(slowest_cruise, v0);
      fastest_cruise = std::max(fastest_cruise, v0);
    }
  }
  // Measured: the horizon passes its velocity bound by 0.0038 at most (between-sample excess,
  // see PositionStepIsReachedWithinEveryBound); the cruise speed then stays in [0.970, 1.0004]
  // m/s (the samples move under a plan at the bound). Asserted with small margins.
  EXPECT_LE(worst, 0.005);
  EXPECT_TRUE(met);
  EXPECT_GE(slowest_cruise, 0.96);
  EXPECT_LE(fastest_cruise, 1.001);
}

// Solves the exported QP again from cold with a solver built on its own matrices.
struct ColdSolve {
  explicit ColdSolve(const AxisQp& qp)
      : solver(static_cast<int>(qp.H.rows()), static_cast<int>(qp.A.rows())) {
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(qp.H);
    mode.H = qp.H;
    mode.H_inv = ldlt.solve(Eigen::MatrixXd::Identity(qp.H.rows(), qp.H.cols()));
    mode.G = ldlt.solve(qp.A.transpose());
    mode.M = qp.A * mode.G;
    status = solver.solve(mode, qp.f, Eigen::VectorXd::Zero(qp.A.rows()), qp.lower, qp.upper, false,
                          10000);
  }
  HorizonModel::Mode mode;
  DualActiveSet solver;
  QpStatus status;
};

TEST(Tracker, SolvedQpMeetsKktAndMatchesAColdSolve) {
  MpcTracker tracker;
  const DesiredHorizon d = waypoint(tracker, Vec4(6.0, 0.0, 0.0, 0.0));
  for (int i = 0; i < 120; ++i) tracker.update(0.01 * i, d);  // accelerating: boxes active
  const AxisQp qp = tracker.axis_qp(0);
  ColdSolve cold(qp);
  ASSERT_EQ(cold.status, QpStatus::solved);
  const DualActiveSet& solver = cold.solver;
  const auto& rows = solver.active_rows();
  ASSERT_GT(rows.size(), 0u);
  // KKT residuals in a scaled form: stationarity relative to the largest term of the gradient
  // sum (H u, f and A' lambda reach ~1e7 here), feasibility relative to each bound.
  const Eigen::VectorXd& u = solver.solution();
  const Eigen::VectorXd Hu = qp.H * u;
  Eigen::VectorXd Atl = Eigen::VectorXd::Zero(u.size());
  for (size_t j = 0; j < rows.size(); ++j) {
    EXPECT_GE(solver.multipliers()[j], 0.0);
    Atl += solver.multipliers()[j] * solver.active_sides()[j] * qp.A.row(rows[j]).transpose();
  }
  const double scale = std::max(
      {Hu.cwiseAbs().maxCoeff(), qp.f.cwiseAbs().maxCoeff(), Atl.cwiseAbs().maxCoeff(), 1.0});
  const double stationarity = (Hu + qp.f + Atl).cwiseAbs().maxCoeff() / scale;
  EXPECT_LE(stationarity, 1e-9);
  const Eigen::VectorXd c = qp.A * u;
  for (Eigen::Index i = 0; i < c.size(); ++i) {
    EXPECT_LE(c[i] - qp.upper[i], 1e-8 * (1.0 + std::abs(qp.upper[i]))) << "row " << i;
    EXPECT_LE(qp.lower[i] - c[i], 1e-8 * (1.0 + std::abs(qp.lower[i]))) << "row " << i;
  }
  // Complementarity: active rows sit on their bound.
  for (size_t j = 0; j < rows.size(); ++j) {
    const int r = rows[j];
    const double bound = solver.active_sides()[j] > 0 ? qp.upper[r] : qp.lower[r];
    EXPECT_NEAR(c[r], bound, 1e-8 * (1.0 + std::abs(bound))) << "row " << r;
  }
  // The tracker's own (warm-started) solution is the same optimum.
  EXPECT_LE((qp.solution - u).norm(), 1e-8 * (1.0 + u.norm()));
  EXPECT_NEAR(qp.objective, solver.objective(), 1e-9 * (1.0 + std::abs(solver.objective())));
}

TEST(Tracker, SoftQpIsExactWhenTheHardOneIsFeasible) {
  // From rest towards a far goal the first QPs are feasible: the soft QP must give the same plan
  // with every slack zero (the L1 weight exceeds the bound multipliers).
  MpcTracker tracker;
  const DesiredHorizon d = waypoint(tracker, Vec4(6.0, 0.0, 0.0, 0.0));
  tracker.update(0.0, d);
  const AxisQp hard = tracker.axis_qp(0);
  ASSERT_FALSE(hard.softened);
  const HorizonModel model(tracker.params());
  const int n = model.steps(), s = 3 * n;
  AxisQp soft;
  soft.H = Eigen::MatrixXd::Zero(model.soft_variables(), model.soft_variables());
  soft.H.topLeftCorner(n, n) = hard.H;  // the mode (braking or not) of the exported QP
  soft.H.bottomRightCorner(s, s).diagonal().setConstant(2.0 *
                                                        tracker.params().slack_weight_quadratic);
  soft.A = model.C_soft();
  soft.f.resize(model.soft_variables());
  soft.f << hard.f, Eigen::VectorXd::Constant(s, tracker.params().slack_weight_linear);
  soft.lower.resize(model.soft_rows());
  soft.upper.resize(model.soft_rows());
  const double inf = std::numeric_limits<double>::infinity();
  const Eigen::VectorXd& scale = model.row_scale();
  soft.lower << scale.cwiseProduct(hard.lower.head(s)), Eigen::VectorXd::Constant(s, -inf),
      Eigen::VectorXd::Zero(s), hard.lower.tail(n);
  soft.upper << Eigen::VectorXd::Constant(s, inf), scale.cwiseProduct(hard.upper.head(s)),
      Eigen::VectorXd::Constant(s, inf), hard.upper.tail(n);
  ColdSolve cold(soft);
  ASSERT_EQ(cold.status, QpStatus::solved);
  const Eigen::VectorXd& x = cold.solver.solution();
  // Slacks back in the rows' own units (m/s, m/s^2, m/s^3): zero to the solver's tolerance.
  const double slack = x.tail(s).cwiseQuotient(scale).cwiseAbs().maxCoeff();
  EXPECT_LE(slack, 1e-9);  // measured 7.4e-11
  EXPECT_LE((x.head(n) - hard.solution).norm(), 1e-8 * (1.0 + hard.solution.norm()));
}

TEST(Tracker, BadInputThrows) {
  MpcTracker tracker;
  DesiredHorizon d;
  d.position = HorizonSamples::Zero(39, 4);
  EXPECT_THROW(tracker.update(0.0, d), std::invalid_argument);
  d.position = HorizonSamples::Zero(40, 4);
  d.position(5, 1) = std::nan("");
  EXPECT_THROW(tracker.update(0.0, d), std::invalid_argument);
  d.position(5, 1) = 0.0;
  d.velocity = HorizonSamples::Zero(3, 4);
  EXPECT_THROW(tracker.update(0.0, d), std::invalid_argument);
  EXPECT_THROW(tracker.axis_qp(0), std::invalid_argument);
  TrackerParams p;
  p.horizontal.speed = -1.0;
  EXPECT_THROW(MpcTracker{p}, std::invalid_argument);
  p = TrackerParams{};
  p.heading.snap = 0.0;
  EXPECT_THROW(MpcTracker{p}, std::invalid_argument);
  TrackerState s = TrackerState::Zero();
  s(1, 2) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(tracker.reset(s), std::invalid_argument);
}
