// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/world/voxel_world.hpp"

#include <map>
#include <tuple>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

struct Rect {
  int x0, x1, y0, y1;  // inclusive voxel ranges
};

// Occupied runs along x of row (y, z), merged with the open rectangles of the row before.
void merge_row(const VoxelGrid& g, int y, int z, std::map<std::pair<int, int>, Rect>& open,
               std::vector<Rect>& done) {
  std::map<std::pair<int, int>, Rect> next;
  for (int x = 0; x < g.dims().x();) {
    if (g.state({x, y, z}) != CellState::kOccupied) {
      ++x;
      continue;
    }
    const int x0 = x;
    while (x < g.dims().x() && g.state({x, y, z}) == CellState::kOccupied) ++x;
    const auto key = std::make_pair(x0, x - 1);
    const auto it = open.find(key);
    if (it != open.end()) {
      Rect r = it->second;
      r.y1 = y;
      next[key] = r;
      open.erase(it);
    } else {
      next[key] = Rect{x0, x - 1, y, y};
    }
  }
  for (const auto& [key, r] : open) done.push_back(r);
  open.swap(next);
}

}  // namespace

World voxel_world(const OccupancyMap& map, const std::string& name) {
  const VoxelGrid& g = map.grid();
  const double res = g.resolution_m();
  using Key = std::tuple<int, int, int, int>;
  std::map<Key, std::pair<int, int>> open_boxes;  // rectangle -> (z0, z1)
  std::vector<Primitive> boxes;
  const auto emit = [&](const Key& k, int z0, int z1) {
    const auto [x0, x1, y0, y1] = k;
    const Vec3 lo = g.origin_m() + Vec3(x0, y0, z0) * res,
               hi = g.origin_m() + Vec3(x1 + 1, y1 + 1, z1 + 1) * res;
    boxes.push_back(Primitive::make_box(lo, hi, "voxels"));
  };
  for (int z = 0; z < g.dims().z(); ++z) {
    std::map<std::pair<int, int>, Rect> open;
    std::vector<Rect> rects;
    for (int y = 0; y < g.dims().y(); ++y) merge_row(g, y, z, open, rects);
    for (const auto& [key, r] : open) rects.push_back(r);
    std::map<Key, std::pair<int, int>> next;
    for (const Rect& r : rects) {
      const Key k{r.x0, r.x1, r.y0, r.y1};
      const auto it = open_boxes.find(k);
      if (it != open_boxes.end()) {
        next[k] = {it->second.first, z};
        open_boxes.erase(it);
      } else {
        next[k] = {z, z};
      }
    }
    for (const auto& [k, span] : open_boxes) emit(k, span.first, span.second);
    open_boxes.swap(next);
  }
  for (const auto& [k, span] : open_boxes) emit(k, span.first, span.second);
  require(!boxes.empty(), "voxel world: the map has no occupied voxels");
  return World(std::move(boxes), name);
}

}  // namespace dronument
