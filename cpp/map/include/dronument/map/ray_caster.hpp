// SPDX-License-Identifier: BSD-3-Clause
// Fast batch ray casting: a two-level voxel walk (3-D DDA) over bit-packed 4^3 bricks that
// leaps across empty space in precomputed empty boxes.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "dronument/core/empty_boxes.hpp"
#include "dronument/core/types.hpp"
#include "dronument/map/voxel_grid.hpp"

namespace dronument {

/// Casts rays against the occupied voxels of a VoxelGrid. Unknown and free voxels both let a
/// ray pass (like OctoMap's castRay with ignoreUnknown).
///
/// The grid is cut into bricks of 4 x 4 x 4 voxels, each holding its occupancy as one 64-bit
/// word. Every empty brick also stores an empty box of bricks around it (grown greedily, face
/// by face, from the largest empty cube centred on it). A ray leaves such a box in one leap,
/// walks bricks next to surfaces one by one, and inside non-empty bricks walks their voxels.
/// It visits the voxels a plain DDA (OctoMap's castRay) visits up to the first occupied one,
/// so it stops at the same voxel, at a fraction of the cost.
class RayCaster {
 public:
  explicit RayCaster(const VoxelGrid& grid);

  /// Range to the entry point of the first occupied voxel, or +inf when none lies within
  /// `max_range_m`. `direction` must have unit length.
  double cast(const Vec3& origin_m, const Vec3& direction, double max_range_m) const;
  /// Same, with the hit point in `hit_m` when there is a hit.
  double cast(const Vec3& origin_m, const Vec3& direction, double max_range_m, Vec3& hit_m) const;

  /// Batch version: origins 1 x 3 (shared) or N x 3; directions N x 3 (normalized here).
  RayHits cast_rays(const PointsRef& origins_m, const PointsRef& directions,
                    double max_range_m) const;

  double resolution_m() const { return resolution_m_; }
  /// Number of bricks holding at least one occupied voxel.
  size_t occupied_bricks() const;

  static constexpr int kBrick = 4;  ///< brick edge in voxels

 private:
  void compute_empty_boxes();
  size_t brick_index(int x, int y, int z) const {
    return (size_t(z) * bricks_.y() + size_t(y)) * bricks_.x() + size_t(x);
  }

  double resolution_m_;
  Vec3 origin_m_;
  Vec3i dims_;                   // voxels, padded to whole bricks
  Vec3i bricks_;                 // bricks per axis
  std::vector<uint64_t> masks_;  // per brick: bit 16 z + 4 y + x of its voxels, 0 when empty
  std::vector<EmptyBox> boxes_;  // per brick: the empty box it may leap across
};

}  // namespace dronument
