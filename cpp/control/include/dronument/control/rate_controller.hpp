// SPDX-License-Identifier: BSD-3-Clause
// The autopilot's inner loop: body rates to body torques.
#pragma once

#include "dronument/dynamics/multirotor_params.hpp"

namespace dronument {

/// Gains per body axis on the rate error, as angular accelerations (the torque is J times the
/// PID output plus the gyroscopic term omega x J omega).
struct RateControllerParams {
  /// Proportional (1/s). With the motors' lag tau the loop is tau s^2 + s + kp:
  /// kp = 0.5 / tau (16 for 0.03 s) damps it at 0.7.
  Vec3 kp_per_s = Vec3(16.0, 16.0, 8.0);
  /// Integral (1/s^2) with its contribution clamped to +- integral_limit (rad/s^2).
  Vec3 ki_per_s2 = Vec3(4.0, 4.0, 2.0);
  Vec3 integral_limit_rad_s2 = Vec3(2.0, 2.0, 1.0);
  /// Derivative on the measurement (dimensionless: rad/s^2 per rad/s^2), 0: none.
  Vec3 kd = Vec3(0.0, 0.0, 0.0);
};

/// Throws std::invalid_argument naming the first field out of range.
void validate(const RateControllerParams& params);

struct RateCommand {
  Vec3 torque_body_nm = Vec3::Zero();
  /// The gyro or the command was not finite: the torque is zero and the state kept.
  bool invalid_input = false;
};

/// P + I (clamped, and frozen while the mixer saturates) + D on the measured rates.
class RateController {
 public:
  explicit RateController(const RateControllerParams& params = {},
                          const MultirotorParams& vehicle = {});

  const RateControllerParams& params() const { return params_; }
  /// One update of `dt_s`. `omega_body_meas` comes from the gyro or the estimator. With
  /// `saturated` (the mixer's flag of the previous step) the integral does not grow.
  RateCommand update(const Vec3& omega_body_cmd, const Vec3& omega_body_meas, double dt_s,
                     bool saturated = false);
  /// Clears the integral and the derivative's memory (after a mode switch).
  void reset();
  const Vec3& integral_rad_s2() const { return integral_; }

 private:
  RateControllerParams params_;
  Vec3 inertia_;
  Vec3 integral_ = Vec3::Zero();
  Vec3 last_omega_ = Vec3::Zero();
  bool has_last_ = false;
};

}  // namespace dronument
