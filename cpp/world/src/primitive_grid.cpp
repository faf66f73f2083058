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
  if ((cell.min.array() > b.max.array()).any() || (cell.max.array() < b.min.array()).any())
    return false;
  for (const auto& c : p.clip) {  // entirely outside a clipping half-space?
    if (c.offset <= -1e299) continue;
    const Vec3 far(c.normal.x() > 0 ? cell.max.x() : cell.min.x(),
                   c.normal.y() > 0 ? cell.max.y() : cell.min.y(),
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

PrimitiveGrid::PrimitiveGrid(const std::vector<Primitive>& primitives, const Aabb& bounds,
                             size_t max_cells, double min_cell_m)
    : origin_m_(bounds.min) {
  const Vec3 size = bounds.size().cwiseMax(Vec3::Constant(1e-3));
  cell_m_ = std::max(min_cell_m, std::cbrt(size.prod() / double(max_cells)));
  dims_ = (size / cell_m_).array().ceil().cast<int>().max(1);
  while (size_t(dims_.prod()) > max_cells) {  // rounding up may overshoot the budget
    cell_m_ *= 1.05;
    dims_ = (size / cell_m_).array().ceil().cast<int>().max(1);
  }
  inv_cell_m_ = 1.0 / cell_m_;
  std::vector<std::vector<uint32_t>> lists(size_t(dims_.prod()));
  for (size_t k = 0; k < primitives.size(); ++k) {
    const Aabb b = primitives[k].bounds();
    const Vec3i lo = ((b.min - origin_m_) / cell_m_).array().floor().cast<int>().max(0);
    const Vec3i hi =
        ((b.max - origin_m_) / cell_m_).array().floor().cast<int>().min(dims_.array() - 1);
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          const Vec3 c0 = origin_m_ + Vec3(x, y, z) * cell_m_;
          if (may_overlap(primitives[k], {c0, c0 + Vec3::Constant(cell_m_)})) {
            lists[(size_t(z) * dims_.y() + y) * dims_.x() + x].push_back(uint32_t(k));
          }
        }
  }
  cells_.resize(lists.size());
  std::vector<uint8_t> occupied(lists.size());
  for (size_t c = 0; c < lists.size(); ++c) {
    cells_[c].first = uint32_t(items_.size());
    for (const uint32_t k : lists[c]) {
      const Primitive& p = primitives[k];
      items_.push_back({p.box.min, p.box.max, k, material_bit(p.material),
                        p.kind == Primitive::Kind::kBox && p.clip[0].offset <= -1e299});
    }
    cells_[c].last = uint32_t(items_.size());
    occupied[c] = !lists[c].empty();
  }
  const std::vector<EmptyBox> boxes = empty_boxes(occupied, dims_);
  for (size_t c = 0; c < cells_.size(); ++c) cells_[c].box = boxes[c];
}

double PrimitiveGrid::first_hit(const std::vector<Primitive>& primitives, const Vec3& o,
                                const Vec3& d, double t_max, int* hit_index,
                                uint8_t pass_materials) const {
  if (hit_index) *hit_index = -1;
  // Per-axis constants, in metres along the ray; the walk state lives in registers. Plane k of
  // axis a (x_a = origin + k * cell) sits at t = plane0[a] + k * plane_step[a]; an axis the ray
  // does not move along has all its planes at +inf. In cell units the ray is g0 + t * gd.
  double inv[3], delta[3], plane0[3], plane_step[3], g0[3], gd[3];
  int step[3];
  double t0 = 0.0, t1 = t_max;
  const double inv_cell = inv_cell_m_;
  for (int a = 0; a < 3; ++a) {
    step[a] = d[a] > 0.0 ? 1 : (d[a] < 0.0 ? -1 : 0);
    const double lo = origin_m_[a], hi = origin_m_[a] + dims_[a] * cell_m_;
    g0[a] = (o[a] - lo) * inv_cell;
    gd[a] = d[a] * inv_cell;
    if (step[a] == 0) {
      if (o[a] < lo || o[a] > hi) return kInf;
      inv[a] = kInf;
      delta[a] = 0.0;
      plane0[a] = kInf;
      plane_step[a] = 0.0;
      continue;
    }
    inv[a] = 1.0 / d[a];
    delta[a] = std::abs(cell_m_ * inv[a]);
    plane0[a] = (lo - o[a]) * inv[a];
    plane_step[a] = cell_m_ * inv[a];
    double ta = plane0[a], tb = (hi - o[a]) * inv[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (t0 > t1) return kInf;
  const int nx = dims_.x(), ny = dims_.y(), nz = dims_.z();
  const size_t stride_z = size_t(nx) * size_t(ny);
  const int up_x = step[0] > 0, up_y = step[1] > 0, up_z = step[2] > 0;
  // The cell holding the ray at t along one axis, kept within [lo, hi]. Inside the grid box
  // coordinates are >= 0 up to rounding, so truncation (and the clamp) is floor.
  auto cell_at = [&](int a, double t, int lo, int hi) {
    return std::clamp(static_cast<int>(g0[a] + t * gd[a]), lo, hi);
  };
  int cx = cell_at(0, t0, 0, nx - 1), cy = cell_at(1, t0, 0, ny - 1),
      cz = cell_at(2, t0, 0, nz - 1);
  // Where the ray leaves the current cell along each axis.
  double tx = plane0[0] + (cx + up_x) * plane_step[0];
  double ty = plane0[1] + (cy + up_y) * plane_step[1];
  double tz = plane0[2] + (cz + up_z) * plane_step[2];
  // Axis-aligned boxes, most of a world, are tested here with the ray's inverse direction.
  auto box_entry = [&](const Item& b, double t_hi) {
    double lo = 0.0, hi = t_hi;
    for (int a = 0; a < 3; ++a) {
      if (step[a] == 0) {  // parallel to this pair of faces: inside the slab or never
        if (o[a] < b.min_m[a] || o[a] > b.max_m[a]) return kInf;
        continue;
      }
      double ta = (b.min_m[a] - o[a]) * inv[a], tb = (b.max_m[a] - o[a]) * inv[a];
      if (ta > tb) std::swap(ta, tb);
      lo = std::max(lo, ta);
      hi = std::min(hi, tb);
    }
    return lo <= hi ? lo : kInf;
  };
  double t = t0, best = t_max;
  int best_index = -1;
  uint32_t seen[4] = {UINT32_MAX, UINT32_MAX, UINT32_MAX, UINT32_MAX}, seen_next = 0;
  while (true) {
    const Cell& cell = cells_[size_t(cz) * stride_z + size_t(cy) * nx + cx];
    if (cell.first == cell.last && cell.box.leap) {
      if (best_index >= 0 && best <= t) break;
      // Leap across the empty box around this cell: out through its nearest face, into the
      // cell beyond that face; along the other axes the ray is still within the box.
      const auto& r = cell.box.reach;
      const int lo_x = cx - r[0], hi_x = cx + r[1], lo_y = cy - r[2], hi_y = cy + r[3];
      const int lo_z = cz - r[4], hi_z = cz + r[5];
      const double exit_x = plane0[0] + (up_x ? hi_x + 1 : lo_x) * plane_step[0];
      const double exit_y = plane0[1] + (up_y ? hi_y + 1 : lo_y) * plane_step[1];
      const double exit_z = plane0[2] + (up_z ? hi_z + 1 : lo_z) * plane_step[2];
      const bool mx = exit_x <= exit_y && exit_x <= exit_z, my = !mx && exit_y <= exit_z;
      t = std::max(t, mx ? exit_x : (my ? exit_y : exit_z));
      if (t > t1) break;
      // The walk never steps back along any axis (rounding could otherwise send a ray that
      // grazes a box's edge to and fro between two boxes), so every leap makes progress.
      cx = mx ? (up_x ? hi_x + 1 : lo_x - 1) : cell_at(0, t, up_x ? cx : lo_x, up_x ? hi_x : cx);
      cy = my ? (up_y ? hi_y + 1 : lo_y - 1) : cell_at(1, t, up_y ? cy : lo_y, up_y ? hi_y : cy);
      cz = !mx && !my ? (up_z ? hi_z + 1 : lo_z - 1)
                      : cell_at(2, t, up_z ? cz : lo_z, up_z ? hi_z : cz);
      if (unsigned(cx) >= unsigned(nx) || unsigned(cy) >= unsigned(ny) ||
          unsigned(cz) >= unsigned(nz))
        break;
      tx = plane0[0] + (cx + up_x) * plane_step[0];
      ty = plane0[1] + (cy + up_y) * plane_step[1];
      tz = plane0[2] + (cz + up_z) * plane_step[2];
      continue;
    }
    for (uint32_t i = cell.first; i < cell.last; ++i) {
      const Item& item = items_[i];
      // A solid met again in a later cell gives the same answer: the best hit, or none (the
      // last few solids tested are remembered).
      const uint32_t k = item.index;
      if ((pass_materials & item.material_bit) || int(k) == best_index || k == seen[0] ||
          k == seen[1] || k == seen[2] || k == seen[3])
        continue;
      seen[seen_next++ & 3u] = k;
      const double hit =
          item.plain_box ? box_entry(item, best) : primitives[item.index].intersect(o, d, best);
      if (std::isfinite(hit) && (best_index < 0 || hit < best)) {
        best = hit;
        best_index = int(item.index);
      }
    }
    // Next cell across the nearest face (branch-free choice: the axis is unpredictable).
    const bool mx = tx <= ty && tx <= tz, my = !mx && ty <= tz, mz = !mx && !my;
    const double cell_exit = mx ? tx : (my ? ty : tz);
    if (best_index >= 0 && best <= cell_exit) break;  // nothing in later cells can be nearer
    if (cell_exit > t1) break;
    t = cell_exit;
    cx += mx ? step[0] : 0;
    cy += my ? step[1] : 0;
    cz += mz ? step[2] : 0;
    if (unsigned(cx) >= unsigned(nx) || unsigned(cy) >= unsigned(ny) ||
        unsigned(cz) >= unsigned(nz))
      break;
    tx += mx ? delta[0] : 0.0;
    ty += my ? delta[1] : 0.0;
    tz += mz ? delta[2] : 0.0;
  }
  if (hit_index) *hit_index = best_index;
  return best_index >= 0 ? best : kInf;
}

bool PrimitiveGrid::contains(const std::vector<Primitive>& primitives, const Vec3& p) const {
  const Vec3i cell = ((p - origin_m_) / cell_m_).array().floor().cast<int>();
  if ((cell.array() < 0).any() || (cell.array() >= dims_.array()).any()) return false;
  const size_t c = (size_t(cell.z()) * dims_.y() + cell.y()) * dims_.x() + cell.x();
  for (uint32_t i = cells_[c].first; i < cells_[c].last; ++i) {
    if (primitives[items_[i].index].contains(p)) return true;
  }
  return false;
}

}  // namespace dronument
