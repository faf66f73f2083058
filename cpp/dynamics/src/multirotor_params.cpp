// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/dynamics/multirotor_params.hpp"

#include <cmath>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {

void validate(const MultirotorParams& p) {
  require_positive(p.mass_kg, "mass_kg");
  require(p.inertia_body_kg_m2.allFinite() && (p.inertia_body_kg_m2.array() > 0.0).all(),
          "inertia_body_kg_m2 must be three positive finite moments");
  // Alternating spins cancel the reaction torques only for an even count.
  require(p.rotor_count >= 4 && p.rotor_count <= kMaxRotors && p.rotor_count % 2 == 0,
          [&] { return "rotor_count must be 4, 6 or 8, got " + std::to_string(p.rotor_count); });
  require_positive(p.arm_length_m, "arm_length_m");
  require(std::isfinite(p.first_rotor_azimuth_rad) && std::isfinite(p.rotor_height_m),
          "first_rotor_azimuth_rad and rotor_height_m must be finite");
  require(p.first_rotor_spin == 1 || p.first_rotor_spin == -1,
          "first_rotor_spin must be +1 (counter-clockwise) or -1 (clockwise)");
  require_positive(p.thrust_coefficient_n_per_rad2_s2, "thrust_coefficient_n_per_rad2_s2");
  require_positive(p.torque_coefficient_m, "torque_coefficient_m");
  require_positive(p.motor_time_constant_s, "motor_time_constant_s");
  require(std::isfinite(p.min_rotor_speed_rad_s) && p.min_rotor_speed_rad_s >= 0.0,
          "min_rotor_speed_rad_s must be finite and non-negative");
  require(
      std::isfinite(p.max_rotor_speed_rad_s) && p.max_rotor_speed_rad_s > p.min_rotor_speed_rad_s,
      "max_rotor_speed_rad_s must be finite and above min_rotor_speed_rad_s");
  require_positive(p.propeller_radius_m, "propeller_radius_m");
  require(std::isfinite(p.rotor_drag_n_s_per_m_rad) && p.rotor_drag_n_s_per_m_rad >= 0.0,
          "rotor_drag_n_s_per_m_rad must be finite and non-negative");
  require(p.body_drag_linear_n_s_per_m.allFinite() &&
              (p.body_drag_linear_n_s_per_m.array() >= 0.0).all() &&
              p.body_drag_quadratic_n_s2_per_m2.allFinite() &&
              (p.body_drag_quadratic_n_s2_per_m2.array() >= 0.0).all(),
          "body drag coefficients must be finite and non-negative");
  require(std::isfinite(p.ground_effect_max_gain) && p.ground_effect_max_gain >= 1.0,
          "ground_effect_max_gain must be finite and at least 1");
  require_positive(p.guard_radius_m, "guard_radius_m");
  require_positive(p.guard_height_m, "guard_height_m");
  require_positive(p.rest_height_m, "rest_height_m");
  require(std::isfinite(p.floor_friction) && p.floor_friction >= 0.0,
          "floor_friction must be finite and non-negative");
  require_positive(p.max_touchdown_speed_mps, "max_touchdown_speed_mps");
  require(p.power_efficiency > 0.0 && p.power_efficiency <= 1.0,
          "power_efficiency must be in (0, 1]");
  require_positive(p.gravity_mps2, "gravity_mps2");
}

RotorPositions rotor_positions_body(const MultirotorParams& p) {
  RotorPositions r(p.rotor_count, 3);
  for (int i = 0; i < p.rotor_count; ++i) {
    const double azimuth = p.first_rotor_azimuth_rad + 2.0 * M_PI * i / p.rotor_count;
    r.row(i) << p.arm_length_m * std::cos(azimuth), p.arm_length_m * std::sin(azimuth),
        p.rotor_height_m;
  }
  return r;
}

RotorVector rotor_spins(const MultirotorParams& p) {
  RotorVector s(p.rotor_count);
  for (int i = 0; i < p.rotor_count; ++i) s[i] = (i % 2 == 0 ? 1.0 : -1.0) * p.first_rotor_spin;
  return s;
}

double hover_rotor_speed_rad_s(const MultirotorParams& p) {
  return std::sqrt(p.mass_kg * p.gravity_mps2 /
                   (p.rotor_count * p.thrust_coefficient_n_per_rad2_s2));
}

}  // namespace dronument
