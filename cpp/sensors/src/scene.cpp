// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/sensors/scene.hpp"

#include <cmath>
#include <limits>

#include "dronument/core/check.hpp"

namespace dronument {

Vec3 Walker::position(double t_s) const {
  const double length = (to_m - from_m).norm();
  if (length < 1e-9 || speed_mps <= 0.0) return from_m;
  const double period = 2.0 * length / speed_mps;
  const double phase =
      std::fmod(std::fmod(t_s, period) + period, period) * speed_mps;  // 0 .. 2 length
  const double s = phase <= length ? phase : 2.0 * length - phase;
  return from_m + (to_m - from_m) * (s / length);
}

Scene::Scene(const World& world, std::vector<Walker> walkers, Dust dust)
    : world_(world), walkers_(std::move(walkers)), dust_(dust) {
  for (const auto& w : walkers_) {
    require(w.radius_m > 0 && w.height_m > 0 && w.speed_mps >= 0,
            "a walker needs positive size and speed >= 0");
  }
  require(dust_.probability >= 0 && dust_.probability < 1, "dust probability must lie in [0, 1)");
}

double Scene::solid_range(const Vec3& o, const Vec3& d, double max_range_m, double t_s,
                          uint8_t pass_materials) const {
  double r = world_.cast(o, d, max_range_m, nullptr, pass_materials);
  for (const auto& w : walkers_) {
    const Vec3 feet = w.position(t_s);
    const double t = Primitive::make_cylinder(feet, 2, w.radius_m, feet.z(), feet.z() + w.height_m)
                         .intersect(o, d, std::min(r, max_range_m));
    r = std::min(r, t);
  }
  return r;
}

double Scene::with_dust(double r, double max_range_m, Rng& rng) const {
  if (dust_.probability > 0 && rng.chance(dust_.probability)) {
    const double reach = std::isfinite(r) ? r : max_range_m;
    r = rng.uniform(0.05, 1.0) * reach;
  }
  return r;
}

double Scene::cast(const Vec3& o, const Vec3& d, double max_range_m, double t_s,
                   uint8_t pass_materials, Rng& rng) const {
  return with_dust(solid_range(o, d, max_range_m, t_s, pass_materials), max_range_m, rng);
}

}  // namespace dronument
