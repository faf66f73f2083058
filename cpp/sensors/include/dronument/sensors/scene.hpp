// SPDX-License-Identifier: BSD-3-Clause
// What sensors see at a time: the static world plus moving people and airborne dust.
#pragma once

#include <vector>

#include "dronument/core/random.hpp"
#include "dronument/world/world.hpp"

namespace dronument {

/// A person (or any upright moving obstacle): a vertical cylinder walking back and forth
/// between two floor points at a constant speed. The survey never saw it.
struct Walker {
  Vec3 from_m = Vec3::Zero();  ///< feet, world frame
  Vec3 to_m = Vec3::UnitX();
  double speed_mps = 1.0;
  double radius_m = 0.25;
  double height_m = 1.75;
  Vec3 position(double t_s) const;
};

/// Dust in the air: each beam returns early, at a uniform fraction of its true range, with
/// this probability.
struct Dust {
  double probability = 0.0;
};

/// The world as the sensors see it at time t.
class Scene {
 public:
  explicit Scene(const World& world, std::vector<Walker> walkers = {}, Dust dust = {});

  /// Range along the unit ray at time `t_s` (+inf: nothing within `max_range_m`); materials in
  /// `pass_materials` are passed through; dust may shorten it (drawn from `rng`).
  double cast(const Vec3& origin_m, const Vec3& direction, double max_range_m, double t_s,
              uint8_t pass_materials, Rng& rng) const;
  /// `cast` in two steps: the solids (world and people) alone, then dust on that range; the
  /// same result for the same draws from `rng`.
  double solid_range(const Vec3& origin_m, const Vec3& direction, double max_range_m, double t_s,
                     uint8_t pass_materials) const;
  double with_dust(double range_m, double max_range_m, Rng& rng) const;
  const World& world() const { return world_; }

 private:
  const World& world_;
  std::vector<Walker> walkers_;
  Dust dust_;
};

}  // namespace dronument
