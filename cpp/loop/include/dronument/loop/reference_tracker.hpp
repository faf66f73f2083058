// SPDX-License-Identifier: BSD-3-Clause
// The stage between the desired reference and the controller: it turns the desired trajectory
// into the smooth reference the SO(3) controller tracks (paper, "Control Architecture": the MPC
// tracker's place). `DirectReference` hands the desired trajectory through unchanged.
#pragma once

#include "dronument/control/control_types.hpp"
#include "dronument/sensors/trajectory.hpp"

namespace dronument {

struct TrackerOutput;

/// Produces the controller's reference once per control period from the desired trajectory and
/// the estimate (never ground truth). Frames: whatever frame the desired trajectory and the
/// estimate share (the map frame in the closed loop).
class ReferenceTracker {
 public:
  virtual ~ReferenceTracker() = default;
  /// The reference at `t_s`; called at the control rate with increasing times.
  virtual TrackingReference track(double t_s, const StateEstimate& estimate) = 0;
  /// The last update's solver outcome and predicted horizon, for stages that have one.
  virtual const TrackerOutput* last_output() const { return nullptr; }
  /// The next track() starts afresh from its estimate (the vehicle waited on the floor).
  virtual void restart() {}
};

/// The desired trajectory itself: position, velocity and acceleration interpolated at t, jerk
/// and heading rate by central differences over `difference_s` (the trajectory is piecewise
/// linear in acceleration and heading, so both are piecewise constant).
class DirectReference : public ReferenceTracker {
 public:
  explicit DirectReference(const Trajectory& desired, double difference_s = 1e-3);
  TrackingReference track(double t_s, const StateEstimate& estimate) override;

 private:
  Trajectory desired_;
  double h_;
};

/// The desired trajectory's sample at `t_s` as a tracking reference (jerk and heading rate by
/// central differences over `h_s`).
TrackingReference reference_at(const Trajectory& desired, double t_s, double h_s = 1e-3);

}  // namespace dronument
