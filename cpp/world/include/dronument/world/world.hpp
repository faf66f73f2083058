// SPDX-License-Identifier: BSD-3-Clause
// A simulated world: analytic solids that sensors ray-cast into exactly.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "dronument/core/types.hpp"
#include "dronument/map/occupancy_map.hpp"
#include "dronument/world/primitive.hpp"
#include "dronument/world/primitive_grid.hpp"

namespace dronument {

/// An immutable set of solids in the world frame (metres), with a uniform grid of primitive
/// lists for exact ray casts and point queries.
/// The world is the ground truth the simulated sensors see; a localization map is derived
/// from it only through a simulated survey or, for reference, by voxelization.
class World {
 public:
  explicit World(std::vector<Primitive> primitives, std::string name = "world");

  const std::string& name() const { return name_; }
  const std::vector<Primitive>& primitives() const { return primitives_; }
  Aabb bounds() const { return bounds_; }

  /// Exact range along the unit ray to the first solid, +inf if none within `max_range_m`;
  /// solids whose material bit is in `pass_materials` are passed through (default: glass).
  double cast(const Vec3& origin_m, const Vec3& direction, double max_range_m,
              int* hit_index = nullptr,
              uint8_t pass_materials = material_bit(Material::kGlass)) const;
  /// Batch version: origins 1 x 3 (shared) or N x 3; directions N x 3 (normalized here).
  RayHits cast_rays(const PointsRef& origins_m, const PointsRef& directions, double max_range_m,
                    uint8_t pass_materials = material_bit(Material::kGlass)) const;
  /// True where a point lies inside any solid.
  MaskVector contains(const PointsRef& p_map) const;
  /// Occupancy map of every voxel (of `resolution_m`) that a solid other than glass touches
  /// (a reference octree of what lasers see; it knows no free space).
  OccupancyMap voxelize(double resolution_m) const;

 private:
  std::string name_;
  std::vector<Primitive> primitives_;
  Aabb bounds_;
  std::unique_ptr<PrimitiveGrid> grid_;
};

}  // namespace dronument
