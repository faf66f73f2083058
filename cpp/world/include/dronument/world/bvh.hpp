// SPDX-License-Identifier: BSD-3-Clause
// Bounding-volume hierarchy over primitive boxes: the first hit along a ray in O(log n).
#pragma once

#include <cstdint>
#include <vector>

#include "dronument/world/primitive.hpp"

namespace dronument {

/// Binary BVH, median split on the longest axis, leaves of up to four primitives.
class Bvh {
 public:
  explicit Bvh(const std::vector<Primitive>& primitives);

  /// Nearest hit in [0, t_max] of the unit ray o + t d; index of the primitive or -1.
  double first_hit(const std::vector<Primitive>& primitives, const Vec3& o, const Vec3& d,
                   double t_max, int* hit_index = nullptr) const;
  /// Indices of primitives whose boxes contain `p`.
  template <typename Visit>
  void visit_containing(const Vec3& p, Visit&& visit) const;

 private:
  struct Node {
    Aabb box;
    int32_t left = -1;   // inner node: children at left and left + 1
    int32_t first = 0;   // leaf: primitives order_[first, first + count)
    int32_t count = 0;
  };
  void build(int index, int first, int count, const std::vector<Aabb>& boxes);

  std::vector<Node> nodes_;
  std::vector<int> order_;
};

template <typename Visit>
void Bvh::visit_containing(const Vec3& p, Visit&& visit) const {
  if (nodes_.empty()) return;
  int stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if ((p.array() < node.box.min.array()).any() || (p.array() > node.box.max.array()).any()) continue;
    if (node.count > 0) {
      for (int i = 0; i < node.count; ++i) visit(order_[node.first + i]);
    } else {
      stack[top++] = node.left;
      stack[top++] = node.left + 1;
    }
  }
}

}  // namespace dronument
