// SPDX-License-Identifier: BSD-3-Clause
// A batch of steps in one call: the vehicle under a sequence of rotor commands.
#pragma once

#include <optional>

#include "dronument/dynamics/contact.hpp"
#include "dronument/dynamics/multirotor.hpp"
#include "dronument/dynamics/wind_field.hpp"

namespace dronument {

using RotorCommands = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using Quaternions = Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor>;

/// The states after each step, one row per step: time, position, velocity, attitude as
/// (w, x, y, z), body rates and rotor speeds; `steps` < commands when a collision ended it.
struct MultirotorRun {
  VecX t_s;
  Points p_world;
  Points v_world;
  Quaternions q_world_body;
  Points omega_body;
  RotorCommands rotor_speed_rad_s;
  Eigen::Index steps = 0;
  std::optional<Collision> collision;
};

/// Steps `vehicle` once per row of `commands` (steps x rotors, rad/s) at `dt_s`. The air moves
/// with `wind` at the vehicle's position (advanced each step) or, without a field, at
/// `wind_world_mps`. With a `contact` monitor the run ends at the first collision.
MultirotorRun run(Multirotor& vehicle, const Eigen::Ref<const RotorCommands>& commands, double dt_s,
                  WindField* wind = nullptr, const Vec3& wind_world_mps = Vec3::Zero(),
                  double floor_height_m = -std::numeric_limits<double>::infinity(),
                  const ContactMonitor* contact = nullptr);

}  // namespace dronument
