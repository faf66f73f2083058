// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/map/voxel_grid.hpp"

#include <limits>
#include <stdexcept>
#include <string>

namespace dronument {
namespace {
constexpr size_t kMaxCells = size_t{1} << 31;  // 2 GiB of states: beyond this use a coarser map
}

VoxelGrid::VoxelGrid(const octomap::OcTree& tree, int margin_cells) : resolution_m_(tree.getResolution()) {
  if (tree.getNumLeafNodes() == 0) throw std::invalid_argument("the octree is empty: nothing to rasterize");
  const unsigned max_depth = tree.getTreeDepth();
  octomap::OcTreeKey lo(std::numeric_limits<uint16_t>::max(), std::numeric_limits<uint16_t>::max(),
                        std::numeric_limits<uint16_t>::max());
  octomap::OcTreeKey hi(0, 0, 0);
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const int half = 1 << (max_depth - it.getDepth());  // leaf edge in voxels
    const octomap::OcTreeKey key = tree.adjustKeyAtDepth(it.getKey(), it.getDepth());
    for (int a = 0; a < 3; ++a) {
      // A leaf at depth d covers keys [key - half/2, key + half/2) (key is its center).
      const int first = key[a] - (half >> 1);
      lo[a] = static_cast<uint16_t>(std::min<int>(lo[a], first));
      hi[a] = static_cast<uint16_t>(std::max<int>(hi[a], first + half - 1));
    }
  }
  Eigen::Vector3i first_key;
  for (int a = 0; a < 3; ++a) {
    first_key[a] = static_cast<int>(lo[a]) - margin_cells;
    dims_[a] = static_cast<int>(hi[a]) - static_cast<int>(lo[a]) + 1 + 2 * margin_cells;
  }
  const double cells = static_cast<double>(dims_.x()) * dims_.y() * dims_.z();
  if (cells > static_cast<double>(kMaxCells)) {
    throw std::invalid_argument("the map is too large for a dense grid (" + std::to_string(cells) +
                                " voxels); use a coarser resolution");
  }
  // Key k has its voxel center at (k - tree_max_val + 0.5) * res, so its lower corner is:
  const int key_offset = 1 << (max_depth - 1);
  origin_m_ = (first_key.array() - key_offset).cast<double>().matrix() * resolution_m_;
  states_.assign(static_cast<size_t>(cells), static_cast<uint8_t>(CellState::kUnknown));

  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const int edge = 1 << (max_depth - it.getDepth());
    const octomap::OcTreeKey key = tree.adjustKeyAtDepth(it.getKey(), it.getDepth());
    const auto state = static_cast<uint8_t>(tree.isNodeOccupied(*it) ? CellState::kOccupied : CellState::kFree);
    Vec3i c0;
    for (int a = 0; a < 3; ++a) c0[a] = key[a] - (edge >> 1) - first_key[a];
    for (int k = c0.z(); k < c0.z() + edge; ++k) {
      for (int j = c0.y(); j < c0.y() + edge; ++j) {
        uint8_t* row = &states_[index(c0.x(), j, k)];
        std::fill(row, row + edge, state);
      }
    }
  }
}

}  // namespace dronument
