// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/tracker/tracker_params.hpp"

#include <cmath>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {

namespace {

void require_non_negative(double value, const std::string& name) {
  require(std::isfinite(value) && value >= 0.0,
          [&] { return name + " must be finite and non-negative, got " + std::to_string(value); });
}

void validate_limits(const AxisLimits& l, const std::string& group) {
  require_positive(l.speed, group + ".speed");
  require_positive(l.acceleration, group + ".acceleration");
  require_positive(l.jerk, group + ".jerk");
  require_positive(l.snap, group + ".snap");
}

}  // namespace

void validate(const TrackerParams& p) {
  require_positive(p.control_period_s, "control_period_s");
  // The anchor refuses loops slower than 15 Hz.
  require(p.control_period_s <= 1.0 / 15.0, "control_period_s must be at most 1/15 s (15 Hz)");
  require(p.horizon_steps >= 2 && p.horizon_steps <= 200, [&] {
    return "horizon_steps must be in [2, 200], got " + std::to_string(p.horizon_steps);
  });
  require_positive(p.horizon_step_s, "horizon_step_s");
  require_non_negative(p.weight_position, "weight_position");
  require_non_negative(p.weight_velocity, "weight_velocity");
  require_non_negative(p.weight_acceleration, "weight_acceleration");
  require_non_negative(p.weight_jerk, "weight_jerk");
  require_positive(p.weight_snap, "weight_snap");
  require_non_negative(p.braking_weight_velocity, "braking_weight_velocity");
  require(p.braking_samples >= 1 && p.braking_samples <= p.horizon_steps,
          "braking_samples must be in [1, horizon_steps]");
  require(p.relaxed_steps >= 1 && p.relaxed_steps <= p.horizon_steps,
          "relaxed_steps must be in [1, horizon_steps]");
  require_positive(p.slack_weight_linear, "slack_weight_linear");
  require_positive(p.slack_weight_quadratic, "slack_weight_quadratic");
  require_non_negative(p.snap_tolerance, "snap_tolerance");
  require(p.max_iterations >= 1, "max_iterations must be at least 1");
  validate_limits(p.horizontal, "horizontal");
  validate_limits(p.ascending, "ascending");
  validate_limits(p.descending, "descending");
  validate_limits(p.heading, "heading");
}

}  // namespace dronument
