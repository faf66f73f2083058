// SPDX-License-Identifier: BSD-3-Clause
// The enums' lower-case names: the Python labels, the DOT node names, the messages.
#include "dronument/safety/safety_types.hpp"

namespace dronument {

namespace {

template <size_t N, typename E>
const char* lookup(const char* const (&names)[N], E value) {
  const int i = static_cast<int>(value);
  return i >= 0 && i < static_cast<int>(N) ? names[i] : "unknown";
}

}  // namespace

const char* name(SafetyAction action) {
  static const char* const names[] = {
      "none", "warn",          "hold",  "terminate_trajectory", "return_to_takeoff",
      "land", "failsafe_land", "disarm"};
  return lookup(names, action);
}

const char* name(FlightMode mode) {
  static const char* const names[] = {"manual", "semi_autonomous", "autonomous"};
  return lookup(names, mode);
}

const char* name(SafetyState state) {
  static const char* const names[] = {"nominal",
                                      "warning",
                                      "hold",
                                      "trajectory_terminated",
                                      "returning",
                                      "landing",
                                      "failsafe_landing",
                                      "operator_control",
                                      "disarmed"};
  return lookup(names, state);
}

const char* name(SafetyCheck check) {
  static const char* const names[] = {"sensor_timeout",      "sensor_frozen",     "sensor_rate",
                                      "estimate_missing",    "mcl_ambiguous",     "mcl_lost",
                                      "icp_rejected",        "innovation",        "covariance",
                                      "disagreement",        "position_error",    "tilt",
                                      "tilt_error",          "heading_error",     "throttle",
                                      "battery_low",         "battery_critical",  "battery_sag",
                                      "battery_return_time", "battery_land_time", "safety_area",
                                      "height_limit",        "obstacle",          "operator_link",
                                      "operator_command",    "touchdown",         "sensor_blank",
                                      "estimate_diverged"};
  return lookup(names, check);
}

const char* name(OperatorCommand command) {
  static const char* const names[] = {"none",
                                      "takeover",
                                      "semi_autonomous",
                                      "autonomous",
                                      "hold",
                                      "terminate_trajectory",
                                      "return_to_takeoff",
                                      "land",
                                      "failsafe_land",
                                      "disarm",
                                      "escalate"};
  return lookup(names, command);
}

}  // namespace dronument
