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
  PrimitiveGrid(const std::vector<Primitive>& primitives, const Aabb& bounds, size_t max_cells = 100000,
                double min_cell_m = 0.25);

  /// Nearest hit in [0, t_max] of the unit ray o + t d, +inf if none; `hit_index` gets the
  /// primitive (or -1).
  /// Primitives whose material bit is in `pass_materials` are ignored.
  double first_hit(const std::vector<Primitive>& primitives, const Vec3& o, const Vec3& d, double t_max,
                   int* hit_index = nullptr, uint8_t pass_materials = 0) const;
  /// Whether `p` lies inside any primitive.
  bool contains(const std::vector<Primitive>& primitives, const Vec3& p) const;

  double cell_m() const { return cell_m_; }

 private:
  Vec3 origin_m_;
  double cell_m_;
  Vec3i dims_;
  std::vector<uint32_t> offsets_;  // CSR: cell c lists items_[offsets_[c] .. offsets_[c + 1])
  std::vector<uint32_t> items_;
  std::vector<EmptyBox> boxes_;  // per empty cell: the empty box a ray may leap across
};

}  // namespace dronument
