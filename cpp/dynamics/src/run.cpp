// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/dynamics/run.hpp"

#include <string>

#include "dronument/core/check.hpp"

namespace dronument {

MultirotorRun run(Multirotor& vehicle, const Eigen::Ref<const RotorCommands>& commands, double dt_s,
                  WindField* wind, const Vec3& wind_world_mps, double floor_height_m,
                  const ContactMonitor* contact) {
  const int n = vehicle.rotor_count();
  require(commands.cols() == n, [&] {
    return "commands must have one column per rotor (" + std::to_string(n) + "), got " +
           std::to_string(commands.cols());
  });
  require_finite(commands, "commands");
  const Eigen::Index steps = commands.rows();
  MultirotorRun out;
  out.t_s.resize(steps);
  out.p_world.resize(steps, 3);
  out.v_world.resize(steps, 3);
  out.q_world_body.resize(steps, 4);
  out.omega_body.resize(steps, 3);
  out.rotor_speed_rad_s.resize(steps, n);
  RotorVector cmd(n);
  for (Eigen::Index k = 0; k < steps; ++k) {
    cmd = commands.row(k).transpose();
    const Vec3 air = wind ? wind->at(vehicle.state().p_world) : wind_world_mps;
    vehicle.step(dt_s, cmd, air, floor_height_m);
    if (wind) wind->advance(dt_s);
    const MultirotorState& s = vehicle.state();
    out.t_s[k] = vehicle.time_s();
    out.p_world.row(k) = s.p_world.transpose();
    out.v_world.row(k) = s.v_world.transpose();
    out.q_world_body.row(k) << s.q_world_body.w(), s.q_world_body.x(), s.q_world_body.y(),
        s.q_world_body.z();
    out.omega_body.row(k) = s.omega_body.transpose();
    out.rotor_speed_rad_s.row(k) = s.rotor_speed_rad_s.transpose();
    out.steps = k + 1;
    if (contact && (out.collision = contact->check(vehicle, floor_height_m))) break;
  }
  out.t_s.conservativeResize(out.steps);
  out.p_world.conservativeResize(out.steps, 3);
  out.v_world.conservativeResize(out.steps, 3);
  out.q_world_body.conservativeResize(out.steps, 4);
  out.omega_body.conservativeResize(out.steps, 3);
  out.rotor_speed_rad_s.conservativeResize(out.steps, n);
  return out;
}

}  // namespace dronument
