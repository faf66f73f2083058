// SPDX-License-Identifier: BSD-3-Clause
// Occupancy map over an OctoMap OcTree, with batch queries and two ray casters.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>

#include <octomap/OcTree.h>

#include "dronument/core/types.hpp"
#include "dronument/map/distance_field.hpp"
#include "dronument/map/ray_caster.hpp"
#include "dronument/map/voxel_grid.hpp"

namespace dronument {

/// Occupancy of a query point: -1 unknown, 0 free, 1 occupied.
using OccupancyVector = Eigen::Matrix<int8_t, Eigen::Dynamic, 1>;

/// A 3-D occupancy map in the map frame (metres). Wraps an OcTree and lazily derives a dense
/// voxel grid, a Euclidean distance field and the fast ray caster from it; any edit drops them.
class OccupancyMap {
 public:
  /// An empty map with voxels of `resolution_m`.
  explicit OccupancyMap(double resolution_m);
  explicit OccupancyMap(std::unique_ptr<octomap::OcTree> tree);
  OccupancyMap(OccupancyMap&&) noexcept;
  OccupancyMap& operator=(OccupancyMap&&) noexcept;
  ~OccupancyMap();

  /// The octree of a dense grid's known voxels, built top-down in one pass: uniform blocks
  /// become single (pruned) leaves, unknown blocks stay absent.
  static OccupancyMap from_grid(const VoxelGrid& grid);
  /// Loads a .bt or .ot file (see read_octree_file for the checks).
  static OccupancyMap load(const std::string& path);
  /// Saves to .bt (max-likelihood, compact) or .ot (full log-odds), atomically.
  void save(const std::string& path) const;

  /// Marks the voxels holding `p_map` occupied.
  void insert_occupied(const PointsRef& p_map);
  /// Marks the voxels holding `p_map` free.
  void insert_free(const PointsRef& p_map);
  /// Integrates a scan taken from `origin_m`: free space along each ray, occupied at its end
  /// (rays longer than `max_range_m` clear space up to that range only).
  void insert_scan(const Vec3& origin_m, const PointsRef& p_map, double max_range_m);

  double resolution_m() const { return tree_->getResolution(); }
  /// Bounds of all known (free or occupied) leaves, voxel extents included.
  Aabb bounds() const;
  /// Bounds of the occupied leaves, voxel extents included.
  Aabb occupied_bounds() const;
  size_t num_leaves() const { return tree_->getNumLeafNodes(); }
  size_t num_occupied_leaves() const;
  /// Centers of occupied voxels at the finest resolution (coarse leaves are expanded).
  Points occupied_voxel_centers() const;

  /// -1 unknown, 0 free, 1 occupied for each point.
  OccupancyVector occupancy(const PointsRef& p_map) const;

  /// Reference ray casting: OctoMap's castRay per ray (unknown voxels let rays pass).
  /// Range is from the origin to the center of the hit voxel, +inf without a hit.
  RayHits cast_rays_octomap(const PointsRef& origins_m, const PointsRef& directions,
                            double max_range_m) const;
  /// Fast ray casting (RayCaster): range to the entry point of the hit voxel.
  RayHits cast_rays(const PointsRef& origins_m, const PointsRef& directions,
                    double max_range_m) const;

  const octomap::OcTree& tree() const { return *tree_; }
  const VoxelGrid& grid() const;
  const DistanceField& distance_field() const;
  const RayCaster& ray_caster() const;

 private:
  void invalidate();

  std::unique_ptr<octomap::OcTree> tree_;
  mutable std::unique_ptr<std::mutex> cache_mutex_;
  mutable std::shared_ptr<const VoxelGrid> grid_;
  mutable std::shared_ptr<const DistanceField> field_;
  mutable std::shared_ptr<const RayCaster> caster_;
  mutable std::shared_ptr<const Aabb> known_box_;  ///< bounds of the known leaves, for castRay

  /// Bounds of every known leaf, computed once per edit.
  const Aabb& known_box() const;
};

}  // namespace dronument
