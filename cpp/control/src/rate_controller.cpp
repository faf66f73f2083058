// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/control/rate_controller.hpp"

#include <cmath>

#include <Eigen/Geometry>

#include "dronument/core/check.hpp"

namespace dronument {

void validate(const RateControllerParams& p) {
  require(p.kp_per_s.allFinite() && (p.kp_per_s.array() > 0.0).all(),
          "kp_per_s must be three positive finite gains");
  require(p.ki_per_s2.allFinite() && (p.ki_per_s2.array() >= 0.0).all(),
          "ki_per_s2 must be three finite non-negative gains");
  require(p.integral_limit_rad_s2.allFinite() && (p.integral_limit_rad_s2.array() >= 0.0).all(),
          "integral_limit_rad_s2 must be three finite non-negative limits");
  require(p.kd.allFinite() && (p.kd.array() >= 0.0).all(),
          "kd must be three finite non-negative gains");
}

RateController::RateController(const RateControllerParams& params, const MultirotorParams& vehicle)
    : params_(params), inertia_(vehicle.inertia_body_kg_m2) {
  validate(params_);
  validate(vehicle);
}

void RateController::reset() {
  integral_.setZero();
  has_last_ = false;
}

RateCommand RateController::update(const Vec3& omega_cmd, const Vec3& omega, double dt_s,
                                   bool saturated) {
  require(dt_s > 0.0 && std::isfinite(dt_s), "dt_s must be a positive finite number of seconds");
  RateCommand out;
  if (!omega_cmd.allFinite() || !omega.allFinite()) {
    out.invalid_input = true;
    return out;
  }
  const RateControllerParams& k = params_;
  const Vec3 error = omega_cmd - omega;
  // Conditional integration: no wind-up while the mixer cannot deliver the torque.
  if (!saturated) {
    integral_ = (integral_ + dt_s * k.ki_per_s2.cwiseProduct(error))
                    .cwiseMax(-k.integral_limit_rad_s2)
                    .cwiseMin(k.integral_limit_rad_s2);
  }
  // Derivative on the measurement: a step of the command gives no kick.
  const Vec3 omega_dot = has_last_ ? Vec3((omega - last_omega_) / dt_s) : Vec3::Zero();
  last_omega_ = omega;
  has_last_ = true;
  const Vec3 alpha = k.kp_per_s.cwiseProduct(error) + integral_ - k.kd.cwiseProduct(omega_dot);
  // Euler: tau = J alpha + omega x J omega.
  out.torque_body_nm = inertia_.cwiseProduct(alpha) + omega.cross(inertia_.cwiseProduct(omega));
  return out;
}

}  // namespace dronument
