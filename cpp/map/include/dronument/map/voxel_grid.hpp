// SPDX-License-Identifier: BSD-3-Clause
// A dense voxel grid aligned with an octree's keys: one byte of occupancy state per voxel.
#pragma once

#include <cstdint>
#include <vector>

#include <octomap/OcTree.h>

#include "dronument/core/types.hpp"

namespace dronument {

enum class CellState : uint8_t { kUnknown = 0, kFree = 1, kOccupied = 2 };

/// Default of the largest dense grid a map may ask for: 2^28 voxels (a 0.1 m grid over about
/// 100 x 60 x 45 m; the states alone take 256 MiB, the distance field 1 GiB more).
constexpr size_t kDefaultMaxGridVoxels = size_t{1} << 28;

/// The largest dense grid allowed, in voxels: the environment variable
/// DRONUMENT_MAX_GRID_VOXELS, else kDefaultMaxGridVoxels. A larger grid is refused with a
/// std::invalid_argument naming the limit before anything is allocated.
size_t max_grid_voxels();

/// Dense grid over the known part of an octree (plus a margin), voxels of the octree's
/// resolution. Cell (i, j, k) spans [origin_m + (i, j, k) * resolution_m, ... + resolution_m).
class VoxelGrid {
 public:
  /// Rasterizes every known leaf of `tree`; `margin_cells` of unknown space pad each side.
  /// Throws std::invalid_argument for an empty tree or one too large to hold densely.
  explicit VoxelGrid(const octomap::OcTree& tree, int margin_cells = 2);
  /// An all-unknown grid of `resolution_m` voxels, aligned with octree keys, covering `box_m`.
  VoxelGrid(double resolution_m, const Aabb& box_m);

  double resolution_m() const { return resolution_m_; }
  const Vec3& origin_m() const { return origin_m_; }
  const Vec3i& dims() const { return dims_; }
  size_t size() const { return states_.size(); }
  Aabb box_m() const { return {origin_m_, origin_m_ + dims_.cast<double>() * resolution_m_}; }

  size_t index(int i, int j, int k) const {
    return (static_cast<size_t>(k) * dims_.y() + j) * dims_.x() + i;
  }
  bool contains(const Vec3i& c) const {
    return (c.array() >= 0).all() && (c.array() < dims_.array()).all();
  }
  /// Cell holding point `p_map` (may lie outside the grid; check with contains()).
  Vec3i cell_of(const Vec3& p_map) const {
    return ((p_map - origin_m_) / resolution_m_).array().floor().cast<int>();
  }
  Vec3 center_of(const Vec3i& c) const {
    return origin_m_ + (c.cast<double>().array() + 0.5).matrix() * resolution_m_;
  }
  CellState state(const Vec3i& c) const {
    return contains(c) ? static_cast<CellState>(states_[index(c.x(), c.y(), c.z())])
                       : CellState::kUnknown;
  }
  const std::vector<uint8_t>& states() const { return states_; }
  std::vector<uint8_t>& states() { return states_; }
  void set(const Vec3i& c, CellState s) {
    states_[index(c.x(), c.y(), c.z())] = static_cast<uint8_t>(s);
  }
  /// Octree key (per axis) of cell (0, 0, 0).
  const Vec3i& first_key() const { return first_key_; }

 private:
  void allocate();

  double resolution_m_;
  Vec3i first_key_;
  Vec3 origin_m_;
  Vec3i dims_;
  std::vector<uint8_t> states_;
};

}  // namespace dronument
