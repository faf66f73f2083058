// SPDX-License-Identifier: BSD-3-Clause
// The supervisor's rules: each observation against its threshold, giving the causes of a step.
#include <cmath>
#include <cstdio>
#include <string>

#include "dronument/safety/safety_supervisor.hpp"

namespace dronument {

namespace {

constexpr double kRadToDeg = 57.29577951308232;
/// Persistence and timeouts are compared with this slack so that a run of exactly the required
/// length on a 10 ms grid counts despite rounding of the summed time.
constexpr double kTimeSlackS = 1e-9;

/// `value` above `limit`; NaN counts as above (an unknown value is not a healthy one).
bool above(double value, double limit) {
  return !(value <= limit);
}
/// `value` below `limit`; NaN counts as below.
bool below(double value, double limit) {
  return !(value >= limit);
}

std::string describe(const char* what, double value, const char* relation, double limit,
                     const char* unit) {
  char text[160];
  std::snprintf(text, sizeof text, "%s %.3g %s %s %.3g %s", what, value, unit, relation, limit,
                unit);
  return text;
}

void add(std::vector<SafetyCause>& out, SafetyCheck check, SafetyAction action,
         std::string message) {
  if (action != SafetyAction::kNone) out.push_back({check, action, std::move(message)});
}

}  // namespace

bool SafetySupervisor::Persistence::update(bool condition, double t_s, double hold_s) {
  if (!condition) {
    running = false;
    return false;
  }
  if (!running) {
    running = true;
    since_s = t_s;
  }
  return t_s - since_s >= hold_s - kTimeSlackS;
}

std::vector<SafetyCause> SafetySupervisor::evaluate(double t_s, const SafetyInputs& in) {
  std::vector<SafetyCause> out;
  check_sensors(t_s, in, out);
  check_estimation(t_s, in, out);
  check_control(t_s, in, out);
  check_battery(in, out);
  check_area(in, out);
  check_link(t_s, in, out);
  return out;
}

void SafetySupervisor::check_sensors(double t_s, const SafetyInputs& in,
                                     std::vector<SafetyCause>& out) const {
  const struct {
    const char* name;
    const StreamInput& input;
    const StreamCheck& check;
  } streams[] = {{"lidar", in.lidar, params_.lidar},
                 {"imu", in.imu, params_.imu},
                 {"range_down", in.range_down, params_.range_down},
                 {"range_up", in.range_up, params_.range_up},
                 {"depth", in.depth, params_.depth}};
  for (const auto& s : streams) {
    if (!s.input.present) continue;
    const double age_s = t_s - s.input.last_message_s;
    const std::string who = std::string(s.name) + " ";
    if (above(age_s, s.check.timeout_s + kTimeSlackS)) {
      add(out, SafetyCheck::kSensorTimeout, s.check.loss_action,
          describe((who + "silent for").c_str(), age_s, ">", s.check.timeout_s, "s"));
    }
    if (s.input.frozen) {
      add(out, SafetyCheck::kSensorFrozen, s.check.loss_action, who + "values frozen");
    }
    if (s.input.blank) {
      add(out, SafetyCheck::kSensorBlank, s.check.loss_action, who + "blank: no valid values");
    }
    if (s.check.min_rate_hz > 0.0 && below(s.input.rate_hz, s.check.min_rate_hz)) {
      add(out, SafetyCheck::kSensorRate, s.check.rate_action,
          describe((who + "rate").c_str(), s.input.rate_hz, "<", s.check.min_rate_hz, "Hz"));
    }
  }
}

void SafetySupervisor::check_estimation(double t_s, const SafetyInputs& in,
                                        std::vector<SafetyCause>& out) {
  const SafetyParams& p = params_;
  const double age_s = t_s - in.estimate_time_s;
  if (!in.estimate_valid) {
    add(out, SafetyCheck::kEstimateMissing, SafetyAction::kFailsafeLand, "estimate not finite");
  } else if (above(age_s, p.estimate_timeout_s + kTimeSlackS)) {
    add(out, SafetyCheck::kEstimateMissing, SafetyAction::kFailsafeLand,
        describe("estimate age", age_s, ">", p.estimate_timeout_s, "s"));
  }
  if (in.mcl == MclHealth::kAmbiguous) {
    add(out, SafetyCheck::kMclAmbiguous, SafetyAction::kWarn, "MCL ambiguous (rival modes)");
  }
  if (mcl_lost_.update(in.mcl == MclHealth::kLost, t_s, p.mcl_lost_s)) {
    add(out, SafetyCheck::kMclLost, p.mcl_lost_action,
        describe("MCL lost for", t_s - mcl_lost_.since_s, ">=", p.mcl_lost_s, "s"));
  }
  if (diverged_.update(in.estimate_diverged, t_s, p.diverged_s)) {
    add(out, SafetyCheck::kEstimateDiverged, p.diverged_action,
        describe("fused state diverged for", t_s - diverged_.since_s, ">=", p.diverged_s, "s"));
  } else if (in.estimate_diverged) {
    add(out, SafetyCheck::kEstimateDiverged, SafetyAction::kWarn,
        "fused state diverged (the scans do not fit the map there)");
  }
  if (in.icp_rejected_run >= p.icp_rejected_warn) {
    const bool land = in.icp_rejected_run >= p.icp_rejected_land;
    add(out, SafetyCheck::kIcpRejected, land ? SafetyAction::kLand : SafetyAction::kWarn,
        std::to_string(in.icp_rejected_run) + " ICP results rejected in a row (limit " +
            std::to_string(land ? p.icp_rejected_land : p.icp_rejected_warn) + ")");
  }
  if (above(in.innovation_m, p.innovation_land_m)) {
    add(out, SafetyCheck::kInnovation, SafetyAction::kLand,
        describe("innovation", in.innovation_m, ">", p.innovation_land_m, "m"));
  }
  if (above(std::abs(in.innovation_heading_rad), p.innovation_heading_land_rad)) {
    add(out, SafetyCheck::kInnovation, SafetyAction::kLand,
        describe("heading innovation", std::abs(in.innovation_heading_rad) * kRadToDeg, ">",
                 p.innovation_heading_land_rad * kRadToDeg, "deg"));
  }
  const double cov = in.position_cov_trace_m2;
  if (above(cov, p.covariance_warn_m2)) {
    const bool land = above(cov, p.covariance_land_m2);
    add(out, SafetyCheck::kCovariance, land ? SafetyAction::kLand : SafetyAction::kWarn,
        describe("position covariance trace", cov, ">",
                 land ? p.covariance_land_m2 : p.covariance_warn_m2, "m^2"));
  }
  const double gap = in.mcl_fused_disagreement_m;
  if (above(gap, p.disagreement_warn_m)) {
    // A fused state flagged diverged is the localizer's own finding: an MCL estimate elsewhere
    // is its recovery under way, and the diverged rule bounds how long that may take.
    const bool land = above(gap, p.disagreement_land_m) && !in.estimate_diverged;
    add(out, SafetyCheck::kDisagreement, land ? p.disagreement_action : SafetyAction::kWarn,
        describe("MCL against fused", gap, ">",
                 land ? p.disagreement_land_m : p.disagreement_warn_m, "m"));
  }
}

void SafetySupervisor::check_control(double t_s, const SafetyInputs& in,
                                     std::vector<SafetyCause>& out) {
  const SafetyParams& p = params_;
  const bool on = in.airborne && !(muting_ && t_s < muted_until_s_ - kTimeSlackS);
  const double tilt_error = std::abs(in.tilt_error_rad);
  // The persistence timers run only while the checks are on: a run starts afresh after a mute.
  const bool flipped = tilt_error_.update(on && above(tilt_error, p.tilt_error_disarm_rad), t_s,
                                          p.tilt_error_disarm_s);
  const bool saturated =
      throttle_.update(on && above(in.throttle, p.throttle_land), t_s, p.throttle_land_s);
  if (!on) return;
  const double e = in.position_error_m;
  if (above(e, p.position_error_failsafe_m)) {
    add(out, SafetyCheck::kPositionError, SafetyAction::kFailsafeLand,
        describe("position error", e, ">", p.position_error_failsafe_m, "m"));
  } else if (above(e, p.position_error_land_m)) {
    add(out, SafetyCheck::kPositionError, SafetyAction::kLand,
        describe("position error", e, ">", p.position_error_land_m, "m"));
  } else if (above(e, p.position_error_warn_m)) {
    add(out, SafetyCheck::kPositionError, SafetyAction::kWarn,
        describe("position error", e, ">", p.position_error_warn_m, "m"));
  }
  if (above(std::abs(in.tilt_rad), p.tilt_land_rad)) {
    add(out, SafetyCheck::kTilt, SafetyAction::kLand,
        describe("tilt", std::abs(in.tilt_rad) * kRadToDeg, ">", p.tilt_land_rad * kRadToDeg,
                 "deg"));
  }
  if (flipped) {
    add(out, SafetyCheck::kTiltError, SafetyAction::kDisarm,
        describe("tilt error held for", t_s - tilt_error_.since_s, ">=", p.tilt_error_disarm_s,
                 "s"));
  }
  const double heading = std::abs(in.heading_error_rad);
  if (above(heading, p.heading_error_warn_rad)) {
    const bool land = above(heading, p.heading_error_land_rad);
    add(out, SafetyCheck::kHeadingError, land ? SafetyAction::kLand : SafetyAction::kWarn,
        describe("heading error", heading * kRadToDeg, ">",
                 (land ? p.heading_error_land_rad : p.heading_error_warn_rad) * kRadToDeg, "deg"));
  }
  if (saturated) {
    add(out, SafetyCheck::kThrottle, SafetyAction::kLand,
        describe("throttle saturated for", t_s - throttle_.since_s, ">=", p.throttle_land_s, "s"));
  }
}

void SafetySupervisor::check_battery(const SafetyInputs& in, std::vector<SafetyCause>& out) const {
  if (!in.battery_present) return;
  const SafetyParams& p = params_;
  const BatteryStatus& b = in.battery;
  if (below(b.state_of_charge, p.battery_critical_soc)) {
    add(out, SafetyCheck::kBatteryCritical, SafetyAction::kLand,
        describe("battery", b.state_of_charge * 100.0, "<", p.battery_critical_soc * 100.0, "%"));
  } else if (below(b.state_of_charge, p.battery_low_soc)) {
    add(out, SafetyCheck::kBatteryLow, SafetyAction::kWarn,
        describe("battery", b.state_of_charge * 100.0, "<", p.battery_low_soc * 100.0, "%"));
  }
  const double sag_v = b.expected_voltage_v - b.voltage_v;
  if (above(sag_v, p.battery_sag_v)) {
    add(out, SafetyCheck::kBatterySag, p.battery_sag_action,
        describe("voltage sag below the model", sag_v, ">", p.battery_sag_v, "V"));
  }
  if (!in.airborne) return;
  const double left_s = b.remaining_time_s;
  if (below(left_s, time_to_land_s_ + p.battery_reserve_s)) {
    add(out, SafetyCheck::kBatteryLandTime, SafetyAction::kLand,
        describe("battery time left", left_s, "<", time_to_land_s_ + p.battery_reserve_s, "s") +
            " (landing and reserve)");
  } else if (below(left_s, time_to_return_s_ + p.battery_reserve_s)) {
    add(out, SafetyCheck::kBatteryReturnTime, SafetyAction::kReturnToTakeoff,
        describe("battery time left", left_s, "<", time_to_return_s_ + p.battery_reserve_s, "s") +
            " (return and reserve)");
  }
}

void SafetySupervisor::check_area(const SafetyInputs& in, std::vector<SafetyCause>& out) const {
  if (!in.airborne) return;
  const SafetyParams& p = params_;
  if (!in.inside_safety_area) {
    add(out, SafetyCheck::kSafetyArea, p.geofence_action, "outside the safety area");
  }
  if (below(in.z_world_m, p.min_height_m)) {
    add(out, SafetyCheck::kHeightLimit, p.geofence_action,
        describe("height", in.z_world_m, "<", p.min_height_m, "m"));
  } else if (above(in.z_world_m, p.max_height_m)) {
    add(out, SafetyCheck::kHeightLimit, p.geofence_action,
        describe("height", in.z_world_m, ">", p.max_height_m, "m"));
  }
  const double bumper_m = p.obstacle_margin_m + in.stopping_distance_m;
  if (below(in.obstacle_distance_m, bumper_m)) {
    add(out, SafetyCheck::kObstacle, p.obstacle_action,
        describe("obstacle at", in.obstacle_distance_m, "<", bumper_m, "m") +
            " (margin plus stopping distance)");
  }
}

void SafetySupervisor::check_link(double t_s, const SafetyInputs& in,
                                  std::vector<SafetyCause>& out) const {
  if (!params_.operator_link_required) return;
  const SafetyParams& p = params_;
  const double silent_s = t_s - last_contact_s_;
  if (!above(silent_s, p.link_loss_s + kTimeSlackS)) return;
  SafetyAction action = SafetyAction::kHold;
  if (above(silent_s, p.link_loss_s + p.link_loss_hold_s + kTimeSlackS)) {
    action = p.link_loss_action;
    // A return the battery cannot make becomes a landing in place.
    const bool short_of_energy =
        in.battery_present &&
        below(in.battery.remaining_time_s, time_to_return_s_ + p.battery_reserve_s);
    if (action == SafetyAction::kReturnToTakeoff && short_of_energy) action = SafetyAction::kLand;
  }
  add(out, SafetyCheck::kOperatorLink, action,
      describe("operator link silent for", silent_s, ">", p.link_loss_s, "s"));
}

}  // namespace dronument
