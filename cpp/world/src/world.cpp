// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/world/world.hpp"

#include <cmath>
#include <limits>

#include "dronument/core/check.hpp"
#include "dronument/core/ray_batch.hpp"

namespace dronument {

World::World(std::vector<Primitive> primitives, std::string name)
    : name_(std::move(name)), primitives_(std::move(primitives)), bounds_(Aabb::inverted()) {
  require(!primitives_.empty(), "a world needs at least one primitive");
  for (const auto& p : primitives_) bounds_.extend(p.bounds());
  grid_ = std::make_unique<PrimitiveGrid>(primitives_, bounds_);
}

double World::cast(const Vec3& origin_m, const Vec3& direction, double max_range_m, int* hit_index,
                   uint8_t pass_materials) const {
  return grid_->first_hit(primitives_, origin_m, direction, max_range_m, hit_index, pass_materials);
}

RayHits World::cast_rays(const PointsRef& origins_m, const PointsRef& directions,
                         double max_range_m, uint8_t pass_materials) const {
  return cast_batch(origins_m, directions, max_range_m,
                    [&](const Vec3& o, const Vec3& d, Vec3& hit) {
                      const double r = cast(o, d, max_range_m, nullptr, pass_materials);
                      if (std::isfinite(r)) hit = o + r * d;
                      return r;
                    });
}

MaskVector World::contains(const PointsRef& p_map) const {
  require_finite(p_map, "p_map");
  MaskVector inside = MaskVector::Constant(p_map.rows(), false);
  for (Eigen::Index i = 0; i < p_map.rows(); ++i) {
    inside[i] = grid_->contains(primitives_, p_map.row(i).transpose());
  }
  return inside;
}

OccupancyMap World::voxelize(double resolution_m) const {
  require_positive(resolution_m, "resolution_m");
  OccupancyMap map(resolution_m);
  const double res = resolution_m;
  std::vector<Vec3> centers;
  for (const auto& prim : primitives_) {
    if (prim.material == Material::kGlass) continue;  // lasers pass glass: it is not in a laser map
    const Aabb b = prim.bounds();
    const Vec3i lo = (b.min / res).array().floor().cast<int>();
    const Vec3i hi = (b.max / res).array().floor().cast<int>();
    for (int k = lo.z(); k <= hi.z(); ++k)
      for (int j = lo.y(); j <= hi.y(); ++j)
        for (int i = lo.x(); i <= hi.x(); ++i) {
          const Vec3 corner = Vec3(i, j, k) * res;
          if (prim.touches({corner, corner + Vec3::Constant(res)})) {
            centers.push_back(corner + Vec3::Constant(0.5 * res));
          }
        }
  }
  if (!centers.empty()) {
    map.insert_occupied(
        Eigen::Map<const Points>(centers.data()->data(), Eigen::Index(centers.size()), 3));
  }
  return map;
}

}  // namespace dronument
