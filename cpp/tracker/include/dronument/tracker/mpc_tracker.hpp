// SPDX-License-Identifier: BSD-3-Clause
// The MPC tracker: a virtual vehicle per axis driven by a horizon QP towards the desired
// trajectory; its state is the smooth reference the controller tracks.
#pragma once

#include <array>
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "dronument/tracker/dual_active_set.hpp"
#include "dronument/tracker/horizon_model.hpp"
#include "dronument/tracker/tracker_params.hpp"

namespace dronument {

/// Axes of the tracker, in row order: x, y, z of the world frame (m, z up) and heading (rad).
constexpr int kTrackerAxes = 4;
constexpr int kHeadingAxis = 3;

/// Chain states of the four axes: row = axis (x, y, z, heading), column = derivative
/// (position, velocity, acceleration, jerk).
using TrackerState = Eigen::Matrix<double, kTrackerAxes, kChainOrder, Eigen::RowMajor>;
/// One row per horizon step, one column per axis (x, y, z, heading).
using HorizonSamples = Eigen::Matrix<double, Eigen::Dynamic, kTrackerAxes, Eigen::RowMajor>;
/// One row per horizon step; column 4 a + q holds derivative q of axis a.
using HorizonStates =
    Eigen::Matrix<double, Eigen::Dynamic, kTrackerAxes * kChainOrder, Eigen::RowMajor>;
/// Desired (x, y, z, heading) at a time (s).
using ReferenceFunction = std::function<Vec4(double)>;

/// The desired trajectory at the horizon times (MpcTracker::horizon_times_s after the update
/// time). Derivatives left empty are zero (a waypoint or a path without timing).
struct DesiredHorizon {
  HorizonSamples position;
  HorizonSamples velocity;
  HorizonSamples acceleration;
  HorizonSamples jerk;
};

struct TrackerOutput {
  double t_s = 0.0;
  /// The virtual vehicle one control period later: position to jerk per axis; heading wrapped to
  /// [-pi, pi), its rate in column 1.
  TrackerState reference = TrackerState::Zero();
  /// Predicted states x_1..x_N at the horizon times (heading unwrapped from the current one).
  HorizonStates horizon;
  /// Per axis: `solved` (every box met at the samples), `softened` (the hard QP was infeasible
  /// and the soft QP's least excess was flown) or `max_iterations`.
  std::array<QpStatus, kTrackerAxes> status{};
  std::array<int, kTrackerAxes> iterations{};
  std::array<double, kTrackerAxes> solve_time_s{};
  std::array<bool, kTrackerAxes> braking{};
};

/// The QP one axis solved in the last update: min 1/2 U' H U + f' U s.t. lower <= A U <= upper,
/// U the snap over the horizon (A: velocity, acceleration, jerk rows of x_1..x_N, then snap), or
/// when `softened` the soft QP over [U; t] (HorizonModel).
struct AxisQp {
  bool softened = false;
  MatX H;
  Eigen::VectorXd f;
  MatX A;
  Eigen::VectorXd lower;
  Eigen::VectorXd upper;
  /// The solution the tracker found and its objective 1/2 U' H U + f' U.
  Eigen::VectorXd solution;
  double objective = 0.0;
};

/// mrs_uav_trackers' MPC tracker rebuilt: four QPs per step (x, y, z, heading), each warm-started
/// from its previous active set. A reference generator, not a feedback loop: the measured state of
/// the vehicle enters only through reset().
class MpcTracker {
 public:
  explicit MpcTracker(const TrackerParams& params = {});

  const TrackerParams& params() const { return params_; }
  /// Times of x_1..x_N after the update time (s): one control period, then horizon_step_s each.
  const Eigen::VectorXd& horizon_times_s() const { return model_.times_s(); }
  const TrackerState& state() const { return state_; }
  /// Places the virtual vehicle (for example at the measured state at takeoff); keeps the active
  /// sets as warm starts.
  void reset(const TrackerState& state);

  /// One control period: solves the four QPs and advances the virtual vehicle by the first input.
  TrackerOutput update(double t_s, const DesiredHorizon& desired);
  TrackerOutput update(double t_s, const DesiredHorizon& desired, const TrackerState& state);
  /// The same with the reference sampled at t_s + horizon_times_s().
  TrackerOutput update(double t_s, const ReferenceFunction& reference);

  /// The QP of `axis` (0..3) in the last update, with the bounds it was solved with.
  AxisQp axis_qp(int axis) const;

 private:
  struct AxisData {
    Eigen::VectorXd f, d, lower, upper;
    Eigen::VectorXd soft_f, soft_d, soft_lower, soft_upper;
    bool braking = false;
    bool solved_before = false;
    bool softened = false;
    bool soft_before = false;
  };

  void check(const DesiredHorizon& desired) const;
  Eigen::Matrix<double, Eigen::Dynamic, kChainOrder> axis_reference(const DesiredHorizon& desired,
                                                                    int axis) const;
  void build_bounds(int axis, AxisData& data) const;
  void build_soft_qp(AxisData& data) const;
  QpStatus solve_soft(int axis, int& iterations);
  void solve_axis(int axis, const DesiredHorizon& desired, TrackerOutput& out);

  TrackerParams params_;
  HorizonModel model_;
  std::vector<DualActiveSet> solvers_, soft_solvers_;
  std::vector<int> slack_rows_;
  std::vector<double> slack_sides_;
  std::array<AxisData, kTrackerAxes> data_;
  TrackerState state_ = TrackerState::Zero();
};

/// Angle wrapped to [-pi, pi).
double wrap_angle(double angle_rad);

}  // namespace dronument
