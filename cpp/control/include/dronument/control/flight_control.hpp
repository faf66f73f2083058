// SPDX-License-Identifier: BSD-3-Clause
// The controllers below the tracker flown together: the SO(3) controller at the control rate,
// the body-rate loop and the mixer at the autopilot's (the dynamics') rate.
#pragma once

#include <vector>

#include "dronument/control/mixer.hpp"
#include "dronument/control/rate_controller.hpp"
#include "dronument/control/so3_controller.hpp"
#include "dronument/dynamics/multirotor.hpp"

namespace dronument {

/// One autopilot step's outcome.
struct FlightControlOutput {
  RotorVector rotor_speed_cmd_rad_s;
  ControlStatus status = ControlStatus::kOk;
  bool tilt_limited = false, thrust_limited = false, mixer_saturated = false;
};

/// SO(3) controller, body-rate loop and mixer. `step` runs every autopilot period; the SO(3)
/// controller is updated every `control_every` steps from the estimate and the reference (the
/// body-rate loop uses the estimate's rates at every step, as an autopilot uses its gyros).
class FlightControl {
 public:
  FlightControl(const So3ControllerParams& so3 = {}, const RateControllerParams& rate = {},
                const MultirotorParams& vehicle = {}, int control_every = 5);

  FlightControlOutput step(const StateEstimate& estimate, const TrackingReference& reference,
                           double dt_s);
  /// The same step with the SO(3) controller's level, attitude-only command of `thrust_n`
  /// (updated every `control_every` steps) instead of position control.
  FlightControlOutput step_level(const StateEstimate& estimate, double thrust_n, double dt_s);
  /// The same step with So3Controller::accelerate (a desired specific thrust and heading).
  FlightControlOutput step_accelerate(const StateEstimate& estimate, const Vec3& a_world_mps2,
                                      double heading_rad, double dt_s);
  const So3Command& last_command() const { return command_; }
  /// The mixer's latest rotor speed commands (empty before the first step).
  const RotorVector& last_rotor_command() const { return rotors_; }
  void reset();

 private:
  So3Controller so3_;
  RateController rate_;
  Mixer mixer_;
  FlightControlOutput actuate(const StateEstimate& estimate, double dt_s);
  int control_every_;
  long steps_ = 0;
  So3Command command_;
  RotorVector rotors_;
  bool saturated_ = false;
};

/// Positions (N x 3) of a vehicle flown along `references` (one per dynamics step) with its
/// true state fed back: the perfect-state loop of controller tests and benchmarks. Starts from
/// `start`; the wind is `wind_world_mps`, there is no floor.
Points fly_with_perfect_state(const MultirotorParams& vehicle, FlightControl& control,
                              const MultirotorState& start,
                              const std::vector<TrackingReference>& references, double dt_s,
                              const Vec3& wind_world_mps = Vec3::Zero());

}  // namespace dronument
