// SPDX-License-Identifier: BSD-3-Clause
// Contact of the guarded airframe with the solids of a World, recorded as collisions.
#pragma once

#include <optional>
#include <string>

#include "dronument/dynamics/multirotor.hpp"
#include "dronument/world/world.hpp"

namespace dronument {

/// A contact that ends a flight: the guard touched a solid, or the vehicle hit the floor faster
/// than its legs take.
struct Collision {
  double t_s = 0.0;
  Vec3 p_world = Vec3::Zero();        ///< centre of mass at the contact
  Vec3 contact_world = Vec3::Zero();  ///< the guard point inside the solid
  double speed_mps = 0.0;
  std::string label;  ///< of the solid touched ("floor" for a hard landing)
};

/// Tests points on the guard cylinder (both rims, the rotor-plane ring, inner rings and the
/// axis) against the world. Points within `floor_tolerance_m` above the floor are left to the
/// floor contact of Multirotor::step, so standing and landing are not collisions.
class ContactMonitor {
 public:
  /// Keeps a reference to `world`: it must outlive the monitor.
  ContactMonitor(const World& world, const MultirotorParams& params, int rim_points = 24,
                 double floor_tolerance_m = 0.02);

  /// The first contact at the vehicle's current state, if any.
  std::optional<Collision> check(
      const Multirotor& vehicle,
      double floor_height_m = -std::numeric_limits<double>::infinity()) const;
  /// The sampled guard points in the body frame, one row each.
  const Points& guard_points_body() const { return guard_body_; }

 private:
  const World& world_;
  double max_touchdown_speed_mps_;
  double floor_tolerance_m_;
  Points guard_body_;
};

}  // namespace dronument
