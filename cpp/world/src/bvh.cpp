// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/world/bvh.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace dronument {
namespace {

constexpr int kLeafSize = 4;

// Entry distance of the ray into `box` if it is hit before `t_best`, else +inf.
double box_entry(const Aabb& box, const Vec3& o, const Vec3& inv_d, double t_best) {
  double t0 = 0.0, t1 = t_best;
  for (int a = 0; a < 3; ++a) {
    double ta = (box.min[a] - o[a]) * inv_d[a];
    double tb = (box.max[a] - o[a]) * inv_d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return std::numeric_limits<double>::infinity();
  }
  return t0;
}

}  // namespace

Bvh::Bvh(const std::vector<Primitive>& primitives) {
  std::vector<Aabb> boxes;
  boxes.reserve(primitives.size());
  for (const auto& p : primitives) boxes.push_back(p.bounds());
  order_.resize(primitives.size());
  for (size_t i = 0; i < order_.size(); ++i) order_[i] = int(i);
  if (!primitives.empty()) {
    nodes_.reserve(2 * primitives.size());
    nodes_.emplace_back();
    build(0, 0, int(primitives.size()), boxes);
  }
}

void Bvh::build(int index, int first, int count, const std::vector<Aabb>& boxes) {
  Aabb box = Aabb::inverted();
  for (int i = first; i < first + count; ++i) box.extend(boxes[order_[i]]);
  nodes_[index].box = box;
  if (count <= kLeafSize) {
    nodes_[index].first = first;
    nodes_[index].count = count;
    return;
  }
  int axis = 0;
  box.size().maxCoeff(&axis);
  const int mid = first + count / 2;
  std::nth_element(order_.begin() + first, order_.begin() + mid, order_.begin() + first + count,
                   [&](int a, int b) { return boxes[a].center()[axis] < boxes[b].center()[axis]; });
  const int left = int(nodes_.size());
  nodes_.resize(nodes_.size() + 2);  // the two children sit next to each other
  nodes_[index].left = left;
  build(left, first, mid - first, boxes);
  build(left + 1, mid, first + count - mid, boxes);
}

double Bvh::first_hit(const std::vector<Primitive>& primitives, const Vec3& o, const Vec3& d, double t_max,
                      int* hit_index) const {
  double best = t_max;
  int best_index = -1;
  if (nodes_.empty()) {
    if (hit_index) *hit_index = -1;
    return std::numeric_limits<double>::infinity();
  }
  const Vec3 inv_d = d.cwiseInverse();
  int stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[stack[--top]];
    if (box_entry(node.box, o, inv_d, best) > best) continue;
    if (node.count > 0) {
      for (int i = 0; i < node.count; ++i) {
        const int k = order_[node.first + i];
        const double t = primitives[k].intersect(o, d, best);
        if (std::isfinite(t) && (best_index < 0 || t < best)) {
          best = t;
          best_index = k;
        }
      }
      continue;
    }
    const double tl = box_entry(nodes_[node.left].box, o, inv_d, best);
    const double tr = box_entry(nodes_[node.left + 1].box, o, inv_d, best);
    // Push the farther child first so the nearer one is visited next.
    if (tl <= tr) {
      if (tr <= best) stack[top++] = node.left + 1;
      if (tl <= best) stack[top++] = node.left;
    } else {
      if (tl <= best) stack[top++] = node.left;
      if (tr <= best) stack[top++] = node.left + 1;
    }
  }
  if (hit_index) *hit_index = best_index;
  return best_index >= 0 ? best : std::numeric_limits<double>::infinity();
}

}  // namespace dronument
