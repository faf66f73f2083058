// SPDX-License-Identifier: BSD-3-Clause
// The MPC tracker as the loop's reference stage (paper, "Control Architecture"): a virtual
// vehicle driven over an 8 s horizon towards the desired trajectory, whose smooth state the
// SO(3) controller tracks with feed-forward.
#pragma once

#include "dronument/control/flight_control.hpp"
#include "dronument/dynamics/multirotor.hpp"
#include "dronument/loop/reference_tracker.hpp"
#include "dronument/tracker/mpc_tracker.hpp"

namespace dronument {

/// The desired trajectory sampled at the tracker's horizon times after `t_s`: position,
/// velocity and acceleration interpolated, jerk and the heading rate by central differences over
/// `h_s`; heading unwrapped along the trajectory. Samples past the end repeat the last pose.
DesiredHorizon desired_horizon(const Trajectory& desired, double t_s,
                               const Eigen::VectorXd& horizon_times_s, double h_s = 1e-3);

/// The tracker's state (position to jerk per axis, heading and its rate) as a controller
/// reference.
TrackingReference tracking_reference(const TrackerState& state);

/// MpcTracker on the desired trajectory. The first update (and the first after restart())
/// places the virtual vehicle at the estimate (position, velocity, heading; acceleration and
/// jerk zero); afterwards it is a reference generator that the estimate no longer steers.
class MpcReference : public ReferenceTracker {
 public:
  MpcReference(const Trajectory& desired, const TrackerParams& params);
  TrackingReference track(double t_s, const StateEstimate& estimate) override;
  const TrackerOutput* last_output() const override { return started_ ? &last_ : nullptr; }
  void restart() override { started_ = false; }
  const MpcTracker& tracker() const { return mpc_; }

 private:
  Trajectory desired_;
  MpcTracker mpc_;
  TrackerOutput last_;
  bool started_ = false;
};

/// The true positions (N x 3, one per dynamics step after the start) of a vehicle flying
/// `desired` for `steps` steps with its true state fed back, through a reference stage (the MPC
/// or the desired trajectory itself) updated every `control_every` steps: the perfect-state loop
/// of the tracker's tests and benchmarks. Starts from `start`; no floor, no wind.
/// `references` (if given) receives the stage's reference position per step.
Points fly_tracked_with_perfect_state(const MultirotorParams& vehicle, FlightControl& control,
                                      ReferenceTracker& stage, const MultirotorState& start,
                                      double t0_s, long steps, double dt_s, int control_every,
                                      Points* references = nullptr);

}  // namespace dronument
