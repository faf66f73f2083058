// SPDX-License-Identifier: BSD-3-Clause
// Exact Euclidean distance transform of a voxel grid's occupied cells.
#pragma once

#include <vector>

#include "dronument/map/voxel_grid.hpp"

namespace dronument {

/// Distance in metres from every cell center to the nearest occupied cell center (0 inside
/// occupied cells, +inf where the grid has no occupied cell at all). Separable exact EDT
/// (lower envelope of parabolas, one pass per axis).
class DistanceField {
 public:
  explicit DistanceField(const VoxelGrid& grid);

  const std::vector<float>& distances_m() const { return distance_m_; }
  float at(size_t index) const { return distance_m_[index]; }
  /// Distance at the cell holding `p_map`; `outside_m` for points outside the grid.
  float lookup(const Vec3& p_map, float outside_m) const;

  const Vec3& origin_m() const { return origin_m_; }
  const Vec3i& dims() const { return dims_; }
  double resolution_m() const { return resolution_m_; }

 private:
  double resolution_m_;
  Vec3 origin_m_;
  Vec3i dims_;
  std::vector<float> distance_m_;
};

}  // namespace dronument
