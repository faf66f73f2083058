// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/safety/safety_params.hpp"

#include <cmath>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {

namespace {

void require_non_negative(double value, const std::string& field) {
  require(std::isfinite(value) && value >= 0.0, [&] {
    return field + " must be a finite non-negative number, got " + std::to_string(value);
  });
}

void require_order(double lower, double upper, const std::string& lower_field,
                   const std::string& upper_field) {
  require(lower <= upper, [&] { return lower_field + " must not exceed " + upper_field; });
}

void require_reaction(SafetyAction action, const std::string& field) {
  const int a = static_cast<int>(action);
  require(
      a >= static_cast<int>(SafetyAction::kNone) && a <= static_cast<int>(SafetyAction::kDisarm),
      field + " is not a SafetyAction");
}

void validate_stream(const StreamCheck& s, const std::string& name) {
  require_positive(s.timeout_s, name + ".timeout_s");
  require_non_negative(s.min_rate_hz, name + ".min_rate_hz");
  require_reaction(s.loss_action, name + ".loss_action");
  require_reaction(s.rate_action, name + ".rate_action");
}

}  // namespace

void validate(const SafetyParams& p) {
  validate_stream(p.lidar, "lidar");
  validate_stream(p.imu, "imu");
  validate_stream(p.range_down, "range_down");
  validate_stream(p.range_up, "range_up");
  validate_stream(p.depth, "depth");
  require_positive(p.estimate_timeout_s, "estimate_timeout_s");
  require_non_negative(p.mcl_lost_s, "mcl_lost_s");
  require_reaction(p.mcl_lost_action, "mcl_lost_action");
  require_non_negative(p.diverged_s, "diverged_s");
  require_reaction(p.diverged_action, "diverged_action");
  require(p.icp_rejected_warn > 0, "icp_rejected_warn must be a positive count");
  require(p.icp_rejected_land >= p.icp_rejected_warn,
          "icp_rejected_land must not be below icp_rejected_warn");
  require_positive(p.innovation_land_m, "innovation_land_m");
  require_positive(p.innovation_heading_land_rad, "innovation_heading_land_rad");
  require_positive(p.covariance_warn_m2, "covariance_warn_m2");
  require_positive(p.covariance_land_m2, "covariance_land_m2");
  require_order(p.covariance_warn_m2, p.covariance_land_m2, "covariance_warn_m2",
                "covariance_land_m2");
  require_positive(p.disagreement_warn_m, "disagreement_warn_m");
  require_reaction(p.disagreement_action, "disagreement_action");
  require_positive(p.disagreement_land_m, "disagreement_land_m");
  require_order(p.disagreement_warn_m, p.disagreement_land_m, "disagreement_warn_m",
                "disagreement_land_m");
  require_positive(p.position_error_warn_m, "position_error_warn_m");
  require_positive(p.position_error_land_m, "position_error_land_m");
  require_positive(p.position_error_failsafe_m, "position_error_failsafe_m");
  require_order(p.position_error_warn_m, p.position_error_land_m, "position_error_warn_m",
                "position_error_land_m");
  require_order(p.position_error_land_m, p.position_error_failsafe_m, "position_error_land_m",
                "position_error_failsafe_m");
  require_positive(p.tilt_land_rad, "tilt_land_rad");
  require_positive(p.tilt_error_disarm_rad, "tilt_error_disarm_rad");
  require_non_negative(p.tilt_error_disarm_s, "tilt_error_disarm_s");
  require_positive(p.heading_error_warn_rad, "heading_error_warn_rad");
  require_positive(p.heading_error_land_rad, "heading_error_land_rad");
  require_order(p.heading_error_warn_rad, p.heading_error_land_rad, "heading_error_warn_rad",
                "heading_error_land_rad");
  require(p.throttle_land > 0.0 && p.throttle_land <= 1.0, "throttle_land must lie in (0, 1]");
  require_non_negative(p.throttle_land_s, "throttle_land_s");
  require_non_negative(p.mute_after_switch_s, "mute_after_switch_s");
  require(p.battery_critical_soc >= 0.0 && p.battery_critical_soc <= 1.0,
          "battery_critical_soc must lie in [0, 1]");
  require(p.battery_low_soc >= 0.0 && p.battery_low_soc <= 1.0,
          "battery_low_soc must lie in [0, 1]");
  require_order(p.battery_critical_soc, p.battery_low_soc, "battery_critical_soc",
                "battery_low_soc");
  require_positive(p.battery_sag_v, "battery_sag_v");
  require_reaction(p.battery_sag_action, "battery_sag_action");
  require_positive(p.land_speed_mps, "land_speed_mps");
  require_positive(p.return_speed_mps, "return_speed_mps");
  require_non_negative(p.battery_reserve_s, "battery_reserve_s");
  require(!std::isnan(p.min_height_m) && !std::isnan(p.max_height_m),
          "min_height_m and max_height_m must be numbers (infinite: no limit)");
  require(p.min_height_m < p.max_height_m, "min_height_m must be below max_height_m");
  require_reaction(p.geofence_action, "geofence_action");
  require_non_negative(p.obstacle_margin_m, "obstacle_margin_m");
  require_reaction(p.obstacle_action, "obstacle_action");
  require_positive(p.link_loss_s, "link_loss_s");
  require_non_negative(p.link_loss_hold_s, "link_loss_hold_s");
  require_reaction(p.link_loss_action, "link_loss_action");
  require_non_negative(p.escalation_spacing_s, "escalation_spacing_s");
  const int mode = static_cast<int>(p.initial_mode);
  require(mode >= 0 && mode <= 2, "initial_mode is not a FlightMode");
}

}  // namespace dronument
