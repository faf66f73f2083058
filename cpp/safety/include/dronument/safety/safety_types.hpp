// SPDX-License-Identifier: BSD-3-Clause
// The safety supervisor's vocabulary: ranked actions, flight modes, states, checks, operator
// commands, and the observations the loop hands in at every 100 Hz step.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "dronument/safety/battery.hpp"

namespace dronument {

/// Reactions ranked by severity (PX4's ordering): when several causes are active the most severe
/// wins. Warn only informs; hold and above take the vehicle from the mission.
enum class SafetyAction : int {
  kNone = 0,
  kWarn = 1,
  kHold = 2,                 ///< hover in place, the mission paused
  kTerminateTrajectory = 3,  ///< drop the trajectory and hover where the vehicle stops
  kReturnToTakeoff = 4,      ///< fly back to the takeoff point and land there
  kLand = 5,                 ///< controlled landing in place with position feedback
  kFailsafeLand = 6,         ///< attitude-only descent: level, thrust below hover, no position
  kDisarm = 7,               ///< motors off; final
};

/// Who steers. Manual: operator set-points streamed in; semi-autonomous: the operator's commands
/// filtered against obstacles; autonomous: a mission.
enum class FlightMode : int { kManual = 0, kSemiAutonomous = 1, kAutonomous = 2 };

/// The supervisor's state: the reaction it enforces, or nominal flight (with or without
/// warnings) in an automatic mode, or the operator in command.
enum class SafetyState : int {
  kNominal = 0,
  kWarning = 1,
  kHold = 2,
  kTrajectoryTerminated = 3,
  kReturning = 4,
  kLanding = 5,
  kFailsafeLanding = 6,
  kOperatorControl = 7,
  kDisarmed = 8,
};

/// One rule of the supervisor; a cause names the rule that fired.
enum class SafetyCheck : int {
  kSensorTimeout = 0,
  kSensorFrozen = 1,
  kSensorRate = 2,
  kEstimateMissing = 3,
  kMclAmbiguous = 4,
  kMclLost = 5,
  kIcpRejected = 6,
  kInnovation = 7,
  kCovariance = 8,
  kDisagreement = 9,
  kPositionError = 10,
  kTilt = 11,
  kTiltError = 12,
  kHeadingError = 13,
  kThrottle = 14,
  kBatteryLow = 15,
  kBatteryCritical = 16,
  kBatterySag = 17,
  kBatteryReturnTime = 18,
  kBatteryLandTime = 19,
  kSafetyArea = 20,
  kHeightLimit = 21,
  kObstacle = 22,
  kOperatorLink = 23,
  kOperatorCommand = 24,
  kTouchdown = 25,
  kSensorBlank = 26,
  kEstimateDiverged = 27,
};
/// The last SafetyCheck (for loops over all of them).
constexpr SafetyCheck kLastSafetyCheck = SafetyCheck::kEstimateDiverged;

/// The global localization's health as the supervisor sees it (the loop maps MclStatus onto
/// it: converged is ok, searching ambiguous, lost lost).
enum class MclHealth : int { kOk = 0, kAmbiguous = 1, kLost = 2 };

/// What the operator can send; at most one command per step.
enum class OperatorCommand : int {
  kNone = 0,
  kTakeover = 1,        ///< manual mode, any enforced reaction dropped
  kSemiAutonomous = 2,  ///< (resume) semi-autonomous mode
  kAutonomous = 3,      ///< (resume) autonomous mode
  kHold = 4,
  kTerminateTrajectory = 5,
  kReturnToTakeoff = 6,
  kLand = 7,
  kFailsafeLand = 8,
  kDisarm = 9,
  kEscalate = 10,  ///< one rung up: hold, land, failsafe landing
};

enum class CommandResult : int { kNone = 0, kAccepted = 1, kRefused = 2 };

/// One sensor stream as the loop sees it. A stream marked absent is not checked.
struct StreamInput {
  bool present = true;
  double last_message_s = 0.0;  ///< time of its newest message
  bool frozen = false;          ///< its newest values repeat the previous ones exactly
  /// Its newest message carries no valid value (a depth-camera blackout, a scan without returns).
  bool blank = false;
  double rate_hz = std::numeric_limits<double>::infinity();  ///< measured message rate
};

/// Everything the supervisor watches, filled by the loop at each step. A NaN in a watched value
/// counts as the check failing (an unknown value is not a healthy one).
struct SafetyInputs {
  // Sensors.
  StreamInput lidar, imu, range_down, range_up, depth;
  // Estimation.
  double estimate_time_s = 0.0;  ///< time of the newest fused state estimate
  bool estimate_valid = true;    ///< every value of the estimate finite
  MclHealth mcl = MclHealth::kOk;
  /// The localizer flags its fused state diverged: the scans stop fitting the map there and
  /// the global localization does not vouch for it.
  bool estimate_diverged = false;
  int icp_rejected_run = 0;   ///< consecutive rejected ICP results
  double innovation_m = 0.0;  ///< filter innovation, position
  double innovation_heading_rad = 0.0;
  double position_cov_trace_m2 = 0.0;
  double mcl_fused_disagreement_m = 0.0;
  // Control.
  bool airborne = true;              ///< between takeoff and touchdown; flight checks need it
  bool controller_switched = false;  ///< a controller or tracker switch at this step
  bool touchdown = false;            ///< the loop's touchdown detector fired at this step
  double position_error_m = 0.0;     ///< reference minus estimate
  double tilt_rad = 0.0;
  double tilt_error_rad = 0.0;  ///< desired against estimated attitude
  double heading_error_rad = 0.0;
  double throttle = 0.0;  ///< collective thrust over the maximum, [0, 1]
  // Battery and the way home.
  bool battery_present = true;
  BatteryStatus battery;
  double height_above_ground_m = 0.0;
  double distance_to_takeoff_m = 0.0;
  // Safety area and obstacles.
  bool inside_safety_area = true;  ///< in the map's free space, inside the area's polygon
  double z_world_m = 0.0;          ///< against the height limits
  double obstacle_distance_m = std::numeric_limits<double>::infinity();  ///< map and depth
  double stopping_distance_m = 0.0;  ///< at the present speed and the allowed deceleration
  // The operator.
  OperatorCommand command = OperatorCommand::kNone;
  double operator_heartbeat_s = 0.0;  ///< time of the link's newest heartbeat
};

/// An active cause: the rule, the reaction it demands (after the mode's cap) and why.
struct SafetyCause {
  SafetyCheck check = SafetyCheck::kOperatorCommand;
  SafetyAction action = SafetyAction::kNone;
  std::string message;
};

/// The supervisor's verdict for one step.
struct SafetyStatus {
  double t_s = 0.0;
  SafetyAction action = SafetyAction::kNone;  ///< what the loop must do now
  FlightMode mode = FlightMode::kAutonomous;  ///< the mode the operator selected
  SafetyState state = SafetyState::kNominal;
  std::vector<SafetyCause> causes;  ///< active causes, most severe first
  /// The most severe action the active causes demand; above `action` while an escalation
  /// waits for its spacing.
  SafetyAction demanded = SafetyAction::kNone;
  bool escalation_pending = false;
  bool muted = false;  ///< control checks muted after a controller or tracker switch
  CommandResult command_result = CommandResult::kNone;
  std::string command_message;
  double time_to_land_s = 0.0;    ///< height over the landing speed
  double time_to_return_s = 0.0;  ///< distance over the return speed, plus the landing
};

/// Lower-case names, the same as the Python enums' labels.
const char* name(SafetyAction action);
const char* name(FlightMode mode);
const char* name(SafetyState state);
const char* name(SafetyCheck check);
const char* name(OperatorCommand command);

}  // namespace dronument
