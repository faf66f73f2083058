// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/map/voxel_grid.hpp"

#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>

namespace dronument {
namespace {
constexpr int kKeyOffset = 1 << 15;  // OctoMap's tree_max_val at depth 16
}  // namespace

size_t max_grid_voxels() {
  const char* text = std::getenv("DRONUMENT_MAX_GRID_VOXELS");
  if (text == nullptr || *text == '\0') return kDefaultMaxGridVoxels;
  char* end = nullptr;
  const unsigned long long value = std::strtoull(text, &end, 10);
  if (*end != '\0' || value == 0) {
    throw std::invalid_argument("DRONUMENT_MAX_GRID_VOXELS must be a positive integer, got '" +
                                std::string(text) + "'");
  }
  return size_t(value);
}

void VoxelGrid::allocate() {
  const double cells = static_cast<double>(dims_.x()) * dims_.y() * dims_.z();
  const size_t limit = max_grid_voxels();
  if (cells > static_cast<double>(limit)) {
    throw std::invalid_argument(
        "the dense grid over the map would hold " + std::to_string(size_t(cells)) + " voxels (" +
        std::to_string(dims_.x()) + " x " + std::to_string(dims_.y()) + " x " +
        std::to_string(dims_.z()) + " of " + std::to_string(resolution_m_) +
        " m), above the limit of " + std::to_string(limit) +
        " (DRONUMENT_MAX_GRID_VOXELS): use a coarser resolution, crop the map to the "
        "building, or raise the limit");
  }
  // Key k has its voxel center at (k - tree_max_val + 0.5) * res, so its lower corner is:
  origin_m_ = (first_key_.array() - kKeyOffset).cast<double>().matrix() * resolution_m_;
  states_.assign(static_cast<size_t>(cells), static_cast<uint8_t>(CellState::kUnknown));
}

VoxelGrid::VoxelGrid(double resolution_m, const Aabb& box_m) : resolution_m_(resolution_m) {
  if (!(resolution_m > 0.0)) throw std::invalid_argument("resolution_m must be positive");
  if (box_m.empty()) throw std::invalid_argument("cannot make a grid over an empty box");
  const Vec3i lo = (box_m.min / resolution_m).array().floor().cast<int>();
  const Vec3i hi = (box_m.max / resolution_m).array().floor().cast<int>();
  if ((lo.array() < -kKeyOffset).any() || (hi.array() >= kKeyOffset).any()) {
    throw std::invalid_argument("the box lies outside the octree's addressable volume");
  }
  first_key_ = lo.array() + kKeyOffset;
  dims_ = hi - lo + Vec3i::Ones();
  allocate();
}

VoxelGrid::VoxelGrid(const octomap::OcTree& tree, int margin_cells)
    : resolution_m_(tree.getResolution()) {
  if (tree.getNumLeafNodes() == 0)
    throw std::invalid_argument("the octree is empty: nothing to rasterize");
  const unsigned max_depth = tree.getTreeDepth();
  octomap::OcTreeKey lo(std::numeric_limits<uint16_t>::max(), std::numeric_limits<uint16_t>::max(),
                        std::numeric_limits<uint16_t>::max());
  octomap::OcTreeKey hi(0, 0, 0);
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const int edge = 1 << (max_depth - it.getDepth());  // leaf edge in voxels
    const octomap::OcTreeKey key = it.getKey();
    for (int a = 0; a < 3; ++a) {
      // A leaf at depth d covers keys [key - edge/2, key + edge/2) (key is its center).
      const int first = key[a] - (edge >> 1);
      lo[a] = static_cast<uint16_t>(std::min<int>(lo[a], first));
      hi[a] = static_cast<uint16_t>(std::max<int>(hi[a], first + edge - 1));
    }
  }
  for (int a = 0; a < 3; ++a) {
    first_key_[a] = static_cast<int>(lo[a]) - margin_cells;
    dims_[a] = static_cast<int>(hi[a]) - static_cast<int>(lo[a]) + 1 + 2 * margin_cells;
  }
  allocate();

  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const int edge = 1 << (max_depth - it.getDepth());
    const octomap::OcTreeKey key = it.getKey();
    const auto state =
        static_cast<uint8_t>(tree.isNodeOccupied(*it) ? CellState::kOccupied : CellState::kFree);
    Vec3i c0;
    for (int a = 0; a < 3; ++a) c0[a] = key[a] - (edge >> 1) - first_key_[a];
    for (int k = c0.z(); k < c0.z() + edge; ++k) {
      for (int j = c0.y(); j < c0.y() + edge; ++j) {
        uint8_t* row = &states_[index(c0.x(), j, k)];
        std::fill(row, row + edge, state);
      }
    }
  }
}

}  // namespace dronument
