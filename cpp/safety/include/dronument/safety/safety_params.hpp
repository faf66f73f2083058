// SPDX-License-Identifier: BSD-3-Clause
// The supervisor's thresholds and reactions. Defaults: the ctu-mrs control manager's safety
// checks where it has one (CONTROL.md, "Control manager, the safety checks"); the rest chosen
// for the 5 kg platform in a nave and documented field by field.
#pragma once

#include <limits>

#include "dronument/safety/safety_types.hpp"

namespace dronument {

/// Timeout, rate floor and reactions of one sensor stream.
struct StreamCheck {
  double timeout_s = 0.5;    ///< no message for longer: lost
  double min_rate_hz = 0.0;  ///< a measured rate below it: rate drop (0: not checked)
  SafetyAction loss_action = SafetyAction::kLand;  ///< on timeout, frozen or blank values
  SafetyAction rate_action = SafetyAction::kWarn;
};

struct SafetyParams {
  // Sensors (lidar 10 Hz, IMU 200 Hz, rangefinders 50 Hz, depth camera 30 Hz).
  StreamCheck lidar{0.3, 5.0, SafetyAction::kLand, SafetyAction::kWarn};
  /// The IMUs give the attitude as well as the navigation: while they are silent nothing flies
  /// well; once they are back, position is as good as before, so a landing with it (a longer
  /// silence ages the estimate past `estimate_timeout_s`, a failsafe landing).
  StreamCheck imu{0.05, 100.0, SafetyAction::kLand, SafetyAction::kWarn};
  StreamCheck range_down{0.2, 25.0, SafetyAction::kWarn, SafetyAction::kWarn};
  StreamCheck range_up{0.2, 25.0, SafetyAction::kWarn, SafetyAction::kWarn};
  StreamCheck depth{0.2, 15.0, SafetyAction::kHold, SafetyAction::kWarn};

  // Estimation.
  double estimate_timeout_s = 0.1;  ///< estimate older than this, or invalid: failsafe landing
  double mcl_lost_s = 1.0;          ///< MCL lost for this long: `mcl_lost_action`
  SafetyAction mcl_lost_action = SafetyAction::kLand;
  /// A fused state flagged diverged warns at once; still diverged after this long, the
  /// localizer has not recovered and the position is not to be trusted: `diverged_action`.
  double diverged_s = 2.0;
  SafetyAction diverged_action = SafetyAction::kFailsafeLand;
  int icp_rejected_warn = 5;   ///< consecutive rejected ICP results: warn
  int icp_rejected_land = 20;  ///< ... and land (2 s at 10 Hz)
  double innovation_land_m = 1.5;
  double innovation_heading_land_rad = 1.5707963267948966;  ///< 90 deg
  double covariance_warn_m2 = 0.25;                         ///< trace of the position covariance
  double covariance_land_m2 = 1.0;
  double disagreement_warn_m = 0.5;  ///< MCL against the fused state
  double disagreement_land_m = 1.0;
  /// Beyond `disagreement_land_m` the position is not to be trusted: a landing without
  /// position feedback by default (a warning while the fused state is flagged diverged: the
  /// localizer knows, and `diverged_s` bounds its recovery).
  SafetyAction disagreement_action = SafetyAction::kFailsafeLand;

  // Control (muted for `mute_after_switch_s` after a controller or tracker switch).
  double position_error_warn_m = 0.75;
  double position_error_land_m = 1.5;
  double position_error_failsafe_m = 2.5;
  double tilt_land_rad = 1.3089969389957472;           ///< 75 deg
  double tilt_error_disarm_rad = 0.3490658503988659;   ///< 20 deg ...
  double tilt_error_disarm_s = 0.5;                    ///< ... held this long
  double heading_error_warn_rad = 0.7853981633974483;  ///< 45 deg
  double heading_error_land_rad = 1.5707963267948966;  ///< 90 deg
  double throttle_land = 0.8;    ///< collective above this fraction of the maximum ...
  double throttle_land_s = 1.0;  ///< ... held this long
  double mute_after_switch_s = 1.0;

  // Battery and the way home.
  double battery_low_soc = 0.30;       ///< warn
  double battery_critical_soc = 0.15;  ///< land
  double battery_sag_v = 1.0;          ///< terminal voltage this far below the healthy model: sag
  SafetyAction battery_sag_action = SafetyAction::kLand;
  double land_speed_mps = 0.5;      ///< descent speed of a landing
  double return_speed_mps = 1.0;    ///< horizontal speed of a return
  double battery_reserve_s = 30.0;  ///< margin on the time needed to return or land

  // Safety area and obstacles.
  double min_height_m = -std::numeric_limits<double>::infinity();  ///< world z limits
  double max_height_m = std::numeric_limits<double>::infinity();
  SafetyAction geofence_action = SafetyAction::kLand;
  /// Bumper: an obstacle ahead along the motion (from the guard's rim) closer than this beyond
  /// the stopping distance. The control manager's 1.2 m is all around; ahead, the tracking
  /// error and a map voxel are what the stop may overrun (paths planned 5 cm off the surfaces
  /// pass within 1.2 m of them).
  double obstacle_margin_m = 0.3;
  SafetyAction obstacle_action = SafetyAction::kHold;

  // The operator and the escalation.
  bool operator_link_required = true;
  double link_loss_s = 1.0;       ///< no heartbeat for longer: hold ...
  double link_loss_hold_s = 5.0;  ///< ... then, that much later, `link_loss_action`
  SafetyAction link_loss_action = SafetyAction::kReturnToTakeoff;
  double escalation_spacing_s = 2.0;  ///< at least this long between two escalations
  FlightMode initial_mode = FlightMode::kAutonomous;
};

/// Throws std::invalid_argument naming the first field out of range.
void validate(const SafetyParams& params);

}  // namespace dronument
