// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/dynamics/contact.hpp"

#include <cmath>
#include <vector>

#include "dronument/core/check.hpp"

namespace dronument {

namespace {

// Rings of `n` points at the given radii and heights around the rotor plane, and the axis ends.
Points guard_points(const MultirotorParams& p, int n) {
  const double h = 0.5 * p.guard_height_m, R = p.guard_radius_m;
  const std::vector<std::pair<double, double>> rings = {
      {R, -h}, {R, 0.0}, {R, h}, {0.5 * R, -h}, {0.5 * R, h}};
  Points out(Eigen::Index(rings.size()) * n + 2, 3);
  Eigen::Index row = 0;
  for (const auto& [radius, z] : rings) {
    const int count = radius == R ? n : std::max(8, n / 2);
    for (int i = 0; i < count; ++i) {
      const double a = 2.0 * M_PI * i / count;
      out.row(row++) << radius * std::cos(a), radius * std::sin(a), p.rotor_height_m + z;
    }
  }
  out.row(row++) << 0.0, 0.0, p.rotor_height_m - h;
  out.row(row++) << 0.0, 0.0, p.rotor_height_m + h;
  out.conservativeResize(row, 3);
  return out;
}

}  // namespace

ContactMonitor::ContactMonitor(const World& world, const MultirotorParams& params, int rim_points,
                               double floor_tolerance_m)
    : world_(world),
      max_touchdown_speed_mps_(params.max_touchdown_speed_mps),
      floor_tolerance_m_(floor_tolerance_m) {
  validate(params);
  require(rim_points >= 8, "rim_points must be at least 8");
  require(std::isfinite(floor_tolerance_m) && floor_tolerance_m >= 0.0,
          "floor_tolerance_m must be finite and non-negative");
  guard_body_ = guard_points(params, rim_points);
}

std::optional<Collision> ContactMonitor::check(const Multirotor& vehicle,
                                               double floor_height_m) const {
  require(!std::isnan(floor_height_m), "floor_height_m must not be NaN");
  const MultirotorState& s = vehicle.state();
  Collision c;
  c.t_s = vehicle.time_s();
  c.p_world = s.p_world;
  c.speed_mps = s.v_world.norm();
  if (vehicle.touchdown_speed_mps() > max_touchdown_speed_mps_) {
    c.contact_world = s.p_world;
    c.speed_mps = vehicle.touchdown_speed_mps();
    c.label = "floor";
    return c;
  }
  const Eigen::Matrix3d R = s.q_world_body.toRotationMatrix();
  Points p_world = (guard_body_ * R.transpose()).rowwise() + s.p_world.transpose();
  const MaskVector inside = world_.contains(p_world);
  for (Eigen::Index i = 0; i < p_world.rows(); ++i) {
    if (!inside[i] || p_world(i, 2) < floor_height_m + floor_tolerance_m_) continue;
    c.contact_world = p_world.row(i).transpose();
    for (const Primitive& solid : world_.primitives()) {
      if (solid.contains(c.contact_world)) {
        c.label = solid.label;
        break;
      }
    }
    return c;
  }
  return std::nullopt;
}

}  // namespace dronument
