// SPDX-License-Identifier: BSD-3-Clause
// Physical parameters of a multirotor: the paper's 5 kg guarded platform by default.
#pragma once

#include <Eigen/Core>

#include "dronument/core/types.hpp"

namespace dronument {

/// Most rotors a vehicle may have (state vectors are fixed-size, no heap on the hot path).
constexpr int kMaxRotors = 8;
using RotorVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxRotors, 1>;
using RotorPositions = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor, kMaxRotors, 3>;

/// A multirotor in SI units. Frames: world z up (gravity -z, the floor at a given height),
/// body x forward, y left, z up along the rotor axes (thrust +z_body).
/// Default: a quadrotor in X layout, 5 kg including a 1.5 kg payload, 14" propellers on 0.30 m
/// arms inside a 0.9 m guard ring; hover takes 55 % of the maximum thrust.
struct MultirotorParams {
  double mass_kg = 5.0;
  /// Principal moments about the body axes at the centre of mass.
  Vec3 inertia_body_kg_m2 = Vec3(0.10, 0.10, 0.18);
  /// Rotors evenly spaced on a circle of `arm_length_m` in the body x-y plane, the first at
  /// `first_rotor_azimuth_rad` from +x_body (pi/4: X layout), the rest counter-clockwise.
  int rotor_count = 4;
  double arm_length_m = 0.30;
  double first_rotor_azimuth_rad = 0.7853981633974483;
  /// Height of the rotor plane above the centre of mass, along z_body.
  double rotor_height_m = 0.05;
  /// Spin of the first rotor about +z_body: +1 counter-clockwise, -1 clockwise; neighbours
  /// alternate (on an X quad: front-left CCW, rear-left CW, rear-right CCW, front-right CW).
  int first_rotor_spin = 1;
  /// Thrust per rotor T = kf * omega^2 (N per (rad/s)^2).
  double thrust_coefficient_n_per_rad2_s2 = 2.23e-5;
  /// Reaction torque about z_body of a rotor, opposite to its spin: km * T (metres).
  double torque_coefficient_m = 0.016;
  /// First-order motor lag: d omega / dt = (omega_cmd - omega) / tau.
  double motor_time_constant_s = 0.03;
  /// Commands are saturated to [min, max] rotor speed.
  double min_rotor_speed_rad_s = 80.0;
  double max_rotor_speed_rad_s = 1000.0;
  double propeller_radius_m = 0.178;
  /// Rotor (H-force) drag: per rotor -k * omega * (in-plane air velocity at the rotor), N s/m per
  /// rad/s.
  double rotor_drag_n_s_per_m_rad = 1.0e-4;
  /// Body drag per body axis: -c1 * v_air - c2 * |v_air| * v_air (N s/m and N s^2/m^2).
  Vec3 body_drag_linear_n_s_per_m = Vec3(0.05, 0.05, 0.05);
  Vec3 body_drag_quadratic_n_s2_per_m2 = Vec3(0.06, 0.06, 0.18);
  /// Cheeseman and Bennett (1955): T / T_inf = 1 / (1 - (R / 4 z)^2), z the rotor's height over
  /// the floor, clipped to this gain (the model diverges below z ~ R / 2).
  double ground_effect_max_gain = 1.3;
  /// Guard: a short cylinder around the rotor plane, radius and full height (metres).
  double guard_radius_m = 0.45;
  double guard_height_m = 0.15;
  /// Height of the centre of mass above the floor when the vehicle stands on its legs.
  double rest_height_m = 0.20;
  /// Coulomb friction of the legs on the floor.
  double floor_friction = 0.6;
  /// A touchdown faster than this is a crash, not a landing.
  double max_touchdown_speed_mps = 2.0;
  /// Electrical power = mechanical rotor power / efficiency (motors, ESCs).
  double power_efficiency = 0.75;
  double gravity_mps2 = 9.81;
};

/// Throws std::invalid_argument naming the first field out of range.
void validate(const MultirotorParams& params);
/// Rotor positions in the body frame, one row per rotor (metres).
RotorPositions rotor_positions_body(const MultirotorParams& params);
/// Spin of each rotor about +z_body (+1 CCW, -1 CW).
RotorVector rotor_spins(const MultirotorParams& params);
/// Rotor speed at which the rotors together carry the weight (no ground effect, no wind).
double hover_rotor_speed_rad_s(const MultirotorParams& params);

}  // namespace dronument
