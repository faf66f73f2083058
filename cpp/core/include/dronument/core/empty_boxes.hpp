// SPDX-License-Identifier: BSD-3-Clause
// Empty boxes around the empty cells of a 3-D grid: what a ray may leap across in one step.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "dronument/core/types.hpp"

namespace dronument {

/// Summed-volume table of a 0/1 grid: O(1) test whether a box of cells is all zero.
class BoxSums {
 public:
  BoxSums(const std::vector<uint8_t>& occupied, const Vec3i& n)
      : n_(n), sum_(size_t((n + Vec3i::Ones()).prod()), 0) {
    for (int z = 0; z < n.z(); ++z)
      for (int y = 0; y < n.y(); ++y)
        for (int x = 0; x < n.x(); ++x) {
          at(x + 1, y + 1, z + 1) = occupied[(size_t(z) * n.y() + y) * n.x() + x] +
                                    at(x, y + 1, z + 1) + at(x + 1, y, z + 1) +
                                    at(x + 1, y + 1, z) - at(x, y, z + 1) - at(x, y + 1, z) -
                                    at(x + 1, y, z) + at(x, y, z);
        }
  }
  /// Whether bricks [lo, hi] (inclusive) are all empty; boxes reaching outside are not.
  bool empty(const Vec3i& lo, const Vec3i& hi) const {
    if (lo.x() < 0 || lo.y() < 0 || lo.z() < 0 || hi.x() >= n_.x() || hi.y() >= n_.y() ||
        hi.z() >= n_.z()) {
      return false;
    }
    // Four rows of the table (y0/y1 by z0/z1), each read at x0 and x1.
    const size_t x0 = size_t(lo.x()), x1 = size_t(hi.x()) + 1;
    const size_t y0 = size_t(lo.y()) * stride_y_, y1 = (size_t(hi.y()) + 1) * stride_y_;
    const size_t z0 = size_t(lo.z()) * stride_z_, z1 = (size_t(hi.z()) + 1) * stride_z_;
    const int32_t* s = sum_.data();
    const int32_t *a = s + z1 + y1, *b = s + z1 + y0, *c = s + z0 + y1, *d = s + z0 + y0;
    const int64_t total = (int64_t(a[x1]) - a[x0]) - (int64_t(b[x1]) - b[x0]) -
                          (int64_t(c[x1]) - c[x0]) + (int64_t(d[x1]) - d[x0]);
    return total == 0;
  }

 private:
  int32_t& at(int x, int y, int z) {
    return sum_[(size_t(z) * (n_.y() + 1) + y) * (n_.x() + 1) + x];
  }
  int32_t at(int x, int y, int z) const {
    return sum_[(size_t(z) * (n_.y() + 1) + y) * (n_.x() + 1) + x];
  }
  Vec3i n_;
  std::vector<int32_t> sum_;
  size_t stride_y_ = size_t(n_.x()) + 1, stride_z_ = stride_y_ * (size_t(n_.y()) + 1);
};

/// For an empty cell: how many cells its empty box reaches beyond it towards -x, +x, -y, +y,
/// -z, +z; `leap` when the box is larger than the cell itself.
struct EmptyBox {
  std::array<uint8_t, 6> reach{};
  bool leap = false;
};

/// Per cell of an `n` grid (x fastest) with `occupied` flags: the largest empty cube centred on
/// each empty cell, grown one face at a time, round robin, while it stays empty (so the box
/// stretches along corridors and under ceilings). All zero for occupied cells.
inline std::vector<EmptyBox> empty_boxes(const std::vector<uint8_t>& occupied, const Vec3i& n) {
  const BoxSums sums(occupied, n);
  std::vector<EmptyBox> boxes(occupied.size());
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y) {
      // The empty cube of radius r around cell x - 1 holds the cube of radius r - 1 around x:
      // the search starts there (the same radius as growing from 0, in amortized O(1) steps).
      int previous_r = 0;
      for (int x = 0; x < n.x(); ++x) {
        const size_t index = (size_t(z) * n.y() + y) * n.x() + x;
        if (occupied[index]) {
          previous_r = 0;
          continue;
        }
        const Vec3i c(x, y, z);
        int r = std::max(previous_r - 1, 0);
        while (r < 255 && sums.empty(c.array() - (r + 1), c.array() + (r + 1))) ++r;
        previous_r = r;
        Vec3i lo = c.array() - r, hi = c.array() + r;
        std::array<bool, 6> open{true, true, true, true, true, true};
        for (bool grew = true; grew;) {
          grew = false;
          for (int f = 0; f < 6; ++f) {
            if (!open[f]) continue;
            const int axis = f / 2;
            Vec3i slab_lo = lo, slab_hi = hi;
            if (f % 2 == 0)
              slab_lo[axis] = slab_hi[axis] = lo[axis] - 1;
            else
              slab_lo[axis] = slab_hi[axis] = hi[axis] + 1;
            const int reach = f % 2 == 0 ? c[axis] - slab_lo[axis] : slab_hi[axis] - c[axis];
            if (reach > 255 || !sums.empty(slab_lo, slab_hi)) {
              open[f] = false;
              continue;
            }
            lo = slab_lo.cwiseMin(lo);
            hi = slab_hi.cwiseMax(hi);
            grew = true;
          }
        }
        EmptyBox& box = boxes[index];
        for (int a = 0; a < 3; ++a) {
          box.reach[2 * a] = uint8_t(c[a] - lo[a]);
          box.reach[2 * a + 1] = uint8_t(hi[a] - c[a]);
        }
        box.leap = (hi - lo).maxCoeff() > 0;
      }
    }
  return boxes;
}

}  // namespace dronument
