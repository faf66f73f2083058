// SPDX-License-Identifier: BSD-3-Clause
// Uniform grid over a world's primitives: each cell lists the solids that may overlap it.
#pragma once

#include <cstdint>
#include <vector>

#include "dronument/core/empty_boxes.hpp"
#include "dronument/world/primitive.hpp"

namespace dronument {

/// Cells of equal size over the world's bounds, each listing the primitives whose solid may
/// overlap it (a conservative test: boxes and cylinders by bounds, shells also by radius and
/// clipping planes, so a vault is listed only where its shell is). A ray walks the cells in
/// order, leaping across precomputed empty boxes of cells, and stops at the first cell whose
/// best hit lies inside it; a point query looks at one cell. Large hollow solids (vaults,
/// domes, walls) cost only where they are.
class PrimitiveGrid {
 public:
  /// `max_cells` bounds memory; cells are at least `min_cell_m` wide.
  PrimitiveGrid(const std::vector<Primitive>& primitives, const Aabb& bounds,
                size_t max_cells = 200000, double min_cell_m = 0.25);

  /// Nearest hit in [0, t_max] of the unit ray o + t d, +inf if none; `hit_index` gets the
  /// primitive (or -1).
  /// Primitives whose material bit is in `pass_materials` are ignored.
  double first_hit(const std::vector<Primitive>& primitives, const Vec3& o, const Vec3& d,
                   double t_max, int* hit_index = nullptr, uint8_t pass_materials = 0) const;
  /// Whether `p` lies inside any primitive.
  bool contains(const std::vector<Primitive>& primitives, const Vec3& p) const;

  double cell_m() const { return cell_m_; }

 private:
  // One listed solid, copied into its cell's run so a walk reads memory in order: a plain box
  // (no clipping planes) is tested from these bounds alone, any other kind by its primitive.
  struct Item {
    Vec3 min_m, max_m;
    uint32_t index;
    uint8_t material_bit;
    bool plain_box;
  };
  // A cell: its run items_[first, last) and, when empty, the empty box a ray may leap across.
  struct Cell {
    uint32_t first = 0, last = 0;
    EmptyBox box;
  };
  Vec3 origin_m_;
  double cell_m_, inv_cell_m_;
  Vec3i dims_;
  std::vector<Cell> cells_;  // x fastest
  std::vector<Item> items_;
};

}  // namespace dronument
