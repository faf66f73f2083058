// SPDX-License-Identifier: BSD-3-Clause
// Settings of the MPC tracker: horizon, cost weights and the box limits per axis group.
#pragma once

namespace dronument {

/// Symmetric bounds on the derivatives of one axis group: |v| <= speed, |a| <= acceleration, ...
/// Units: m/s, m/s^2, m/s^3, m/s^4 (heading: rad/s, rad/s^2, rad/s^3, rad/s^4).
struct AxisLimits {
  double speed = 1.0;
  double acceleration = 1.0;
  double jerk = 20.0;
  double snap = 20.0;
};

/// The anchor's tracker (mrs_uav_trackers' MPC tracker): per axis a chain of four integrators
/// (position, velocity, acceleration, jerk) with snap as input, a horizon whose first step is one
/// control period and the rest `horizon_step_s`, box limits from the control manager's defaults.
struct TrackerParams {
  double control_period_s = 0.01;
  int horizon_steps = 40;
  double horizon_step_s = 0.2;
  /// Cost per horizon step on the errors of (position, velocity, acceleration, jerk) and on snap.
  double weight_position = 5000.0;
  double weight_velocity = 0.0;
  double weight_acceleration = 150.0;
  double weight_jerk = 150.0;
  double weight_snap = 1.0;
  /// Braking mode: the velocity weight once the reference stands still over its last samples.
  double braking_weight_velocity = 2000.0;
  int braking_samples = 5;
  /// A bound the current state violates is relaxed to the state's value over this many first
  /// steps (new constraints apply once the virtual state meets them).
  int relaxed_steps = 10;
  /// The boxes hold at the samples only and the grid moves by one control period per update, so
  /// a plan that met them can leave the next QP infeasible. That QP is solved soft instead: the
  /// excess t over the velocity, acceleration and jerk boxes (in HorizonModel::row_scale units)
  /// costs slack_weight_linear * t + slack_weight_quadratic * t^2. The linear weight makes the
  /// penalty exact while it exceeds the scaled bound multipliers (hundreds in the tests): the
  /// boxes then hold whenever they can. Snap stays a hard bound.
  double slack_weight_linear = 1e6;
  double slack_weight_quadratic = 0.5;
  /// The applied snap may exceed its bound by this fraction (solver tolerance), no more.
  double snap_tolerance = 0.01;
  /// Iteration cap of the hard QP; the soft QP (10 N rows) may take 100 N more (its slowest solve
  /// in a 60 s waypoint flight took ~2,300).
  int max_iterations = 400;
  /// Start each QP from the axis' previous active set: the grid moves by one control period, the
  /// length of the first step, so step k of the new horizon lies within step k of the last one.
  bool warm_start = true;
  /// The snap cost is on the snap's difference from the desired trajectory's (from its jerk
  /// samples), so a steady manoeuvre (a circle) is tracked without the lag a cost on the snap
  /// itself (the anchor's) trades for a smaller snap.
  bool snap_feedforward = true;
  AxisLimits horizontal{};
  /// z: upward motion bounded by `ascending`, downward by `descending`.
  AxisLimits ascending{};
  AxisLimits descending{};
  /// Heading rate and acceleration from the control manager (1 rad/s, 1 rad/s^2); jerk and snap
  /// equal the translational ones, so the heading ramps its acceleration as smoothly (~0.3 s).
  AxisLimits heading{1.0, 1.0, 20.0, 20.0};
};

/// Throws std::invalid_argument naming the first field out of range.
void validate(const TrackerParams& params);

}  // namespace dronument
