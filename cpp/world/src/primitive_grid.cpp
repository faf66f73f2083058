// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/world/primitive_grid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace dronument {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Conservative test: may the solid of `p` overlap the box `cell`?
bool may_overlap(const Primitive& p, const Aabb& cell) {
  const Aabb b = p.bounds();
  if ((cell.min.array() > b.max.array()).any() || (cell.max.array() < b.min.array()).any()) return false;
  for (const auto& c : p.clip) {  // entirely outside a clipping half-space?
    if (c.offset <= -1e299) continue;
    const Vec3 far(c.normal.x() > 0 ? cell.max.x() : cell.min.x(), c.normal.y() > 0 ? cell.max.y() : cell.min.y(),
                   c.normal.z() > 0 ? cell.max.z() : cell.min.z());
    if (c.normal.dot(far) < c.offset) return false;
  }
  if (p.kind == Primitive::Kind::kCylinderShell || p.kind == Primitive::Kind::kSphereShell) {
    // Nearest and farthest distances from the shell's axis (or centre) to the cell.
    double near_sq = 0.0, far_sq = 0.0;
    for (int a = 0; a < 3; ++a) {
      if (a == p.axis) continue;
      const double lo = cell.min[a] - p.center[a], hi = cell.max[a] - p.center[a];
      const double n = lo > 0.0 ? lo : (hi < 0.0 ? -hi : 0.0);
      const double f = std::max(std::abs(lo), std::abs(hi));
      near_sq += n * n;
      far_sq += f * f;
    }
    const double outer = p.radius + p.thickness;
    if (near_sq > outer * outer || far_sq < p.radius * p.radius) return false;
  }
  return true;
}

}  // namespace

PrimitiveGrid::PrimitiveGrid(const std::vector<Primitive>& primitives, const Aabb& bounds, size_t max_cells,
                             double min_cell_m)
    : origin_m_(bounds.min) {
  const Vec3 size = bounds.size().cwiseMax(Vec3::Constant(1e-3));
  cell_m_ = std::max(min_cell_m, std::cbrt(size.prod() / double(max_cells)));
  dims_ = (size / cell_m_).array().ceil().cast<int>().max(1);
  while (size_t(dims_.prod()) > max_cells) {  // rounding up may overshoot the budget
    cell_m_ *= 1.05;
    dims_ = (size / cell_m_).array().ceil().cast<int>().max(1);
  }
  std::vector<std::vector<uint32_t>> lists(size_t(dims_.prod()));
  for (size_t k = 0; k < primitives.size(); ++k) {
    const Aabb b = primitives[k].bounds();
    const Vec3i lo = ((b.min - origin_m_) / cell_m_).array().floor().cast<int>().max(0);
    const Vec3i hi = ((b.max - origin_m_) / cell_m_).array().floor().cast<int>().min(dims_.array() - 1);
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          const Vec3 c0 = origin_m_ + Vec3(x, y, z) * cell_m_;
          if (may_overlap(primitives[k], {c0, c0 + Vec3::Constant(cell_m_)})) {
            lists[(size_t(z) * dims_.y() + y) * dims_.x() + x].push_back(uint32_t(k));
          }
        }
  }
  offsets_.reserve(lists.size() + 1);
  offsets_.push_back(0);
  std::vector<uint8_t> occupied(lists.size());
  for (size_t c = 0; c < lists.size(); ++c) {
    items_.insert(items_.end(), lists[c].begin(), lists[c].end());
    offsets_.push_back(uint32_t(items_.size()));
    occupied[c] = !lists[c].empty();
  }
  boxes_ = empty_boxes(occupied, dims_);
}

double PrimitiveGrid::first_hit(const std::vector<Primitive>& primitives, const Vec3& o, const Vec3& d,
                                double t_max, int* hit_index, uint8_t pass_materials) const {
  if (hit_index) *hit_index = -1;
  // Clip the ray to the grid box, in metres along the ray.
  double t0 = 0.0, t1 = t_max;
  Vec3 inv_d;
  for (int a = 0; a < 3; ++a) {
    inv_d[a] = d[a] != 0.0 ? 1.0 / d[a] : kInf;
    const double lo = origin_m_[a], hi = origin_m_[a] + dims_[a] * cell_m_;
    if (d[a] == 0.0) {
      if (o[a] < lo || o[a] > hi) return kInf;
      continue;
    }
    double ta = (lo - o[a]) * inv_d[a], tb = (hi - o[a]) * inv_d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t0 > t1) return kInf;
  Vec3i cell, step;
  Vec3 t_next, t_delta;
  for (int a = 0; a < 3; ++a) {
    step[a] = d[a] > 0.0 ? 1 : (d[a] < 0.0 ? -1 : 0);
    t_delta[a] = std::abs(cell_m_ * inv_d[a]);
  }
  const double inv_cell = 1.0 / cell_m_;
  auto start = [&](double t) {  // (re)start the cell walk at parameter t
    const Vec3 p = o + t * d;
    for (int a = 0; a < 3; ++a) {
      // Inside the grid box the coordinate is >= 0 up to rounding: truncation (and the clamp) is floor.
      cell[a] = std::clamp(static_cast<int>((p[a] - origin_m_[a]) * inv_cell), 0, dims_[a] - 1);
      t_next[a] = step[a] == 0 ? kInf : (origin_m_[a] + (cell[a] + (step[a] > 0)) * cell_m_ - o[a]) * inv_d[a];
    }
  };
  start(t0);
  double t = t0;
  double best = t_max;
  int best_index = -1;
  while (true) {
    const size_t c = (size_t(cell.z()) * dims_.y() + cell.y()) * dims_.x() + cell.x();
    if (offsets_[c] == offsets_[c + 1] && boxes_[c].leap) {
      if (best_index >= 0 && best <= t) break;
      // Leap to where the ray leaves the empty box around this cell.
      const EmptyBox& box = boxes_[c];
      double t_box = kInf;
      for (int a = 0; a < 3; ++a) {
        if (step[a] == 0) continue;
        const int plane = step[a] > 0 ? cell[a] + box.reach[2 * a + 1] + 1 : cell[a] - box.reach[2 * a];
        t_box = std::min(t_box, (origin_m_[a] + plane * cell_m_ - o[a]) * inv_d[a]);
      }
      t = std::max(t, t_box);
      if (t > t1) break;
      const Vec3i before = cell;
      start(t + 1e-9);
      if (cell != before) continue;
    }
    for (uint32_t i = offsets_[c]; i < offsets_[c + 1]; ++i) {
      const Primitive& prim = primitives[items_[i]];
      if (pass_materials & material_bit(prim.material)) continue;
      const double t = prim.intersect(o, d, best);
      if (t <= best && std::isfinite(t) && (best_index < 0 || t < best)) {
        best = t;
        best_index = int(items_[i]);
      }
    }
    const int a = t_next.x() < t_next.y() ? (t_next.x() < t_next.z() ? 0 : 2) : (t_next.y() < t_next.z() ? 1 : 2);
    const double cell_exit = t_next[a];
    if (best_index >= 0 && best <= cell_exit) break;  // nothing in later cells can be nearer
    if (cell_exit > t1) break;
    t = cell_exit;
    cell[a] += step[a];
    if (cell[a] < 0 || cell[a] >= dims_[a]) break;
    t_next[a] += t_delta[a];
  }
  if (hit_index) *hit_index = best_index;
  return best_index >= 0 ? best : kInf;
}

bool PrimitiveGrid::contains(const std::vector<Primitive>& primitives, const Vec3& p) const {
  const Vec3i cell = ((p - origin_m_) / cell_m_).array().floor().cast<int>();
  if ((cell.array() < 0).any() || (cell.array() >= dims_.array()).any()) return false;
  const size_t c = (size_t(cell.z()) * dims_.y() + cell.y()) * dims_.x() + cell.x();
  for (uint32_t i = offsets_[c]; i < offsets_[c + 1]; ++i) {
    if (primitives[items_[i]].contains(p)) return true;
  }
  return false;
}

}  // namespace dronument
