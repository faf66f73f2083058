// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/map/ray_caster.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "dronument/core/empty_boxes.hpp"
#include "dronument/core/ray_batch.hpp"

namespace dronument {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Ray/box slab test in grid units; returns false when the ray misses [0, box_max].
bool clip_to_box(const Vec3& o, const Vec3& d, const Vec3& inv_d, const Vec3& box_max, double& t0,
                 double& t1) {
  t0 = 0.0;
  t1 = kInf;
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.0) {
      if (o[a] < 0.0 || o[a] >= box_max[a]) return false;
      continue;
    }
    double ta = -o[a] * inv_d[a];
    double tb = (box_max[a] - o[a]) * inv_d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t0 <= t1;
}

// floor() for coordinates inside the grid box (>= 0 up to rounding, which the clamp absorbs):
// truncation, without a libm call.
int cell_index(double x, int hi) {
  return std::clamp(static_cast<int>(x), 0, hi);
}

}  // namespace

RayCaster::RayCaster(const VoxelGrid& grid)
    : resolution_m_(grid.resolution_m()), origin_m_(grid.origin_m()) {
  bricks_ = (grid.dims().array() + kBrick - 1) / kBrick;
  dims_ = bricks_ * kBrick;
  masks_.assign(size_t(bricks_.prod()), 0);
  const auto& states = grid.states();
  const Vec3i& n = grid.dims();
  for (int k = 0; k < n.z(); ++k)
    for (int j = 0; j < n.y(); ++j)
      for (int i = 0; i < n.x(); ++i) {
        if (states[grid.index(i, j, k)] != static_cast<uint8_t>(CellState::kOccupied)) continue;
        masks_[brick_index(i / kBrick, j / kBrick, k / kBrick)] |=
            uint64_t{1} << (((k & 3) << 4) | ((j & 3) << 2) | (i & 3));
      }
  compute_empty_boxes();
}

void RayCaster::compute_empty_boxes() {
  std::vector<uint8_t> occupied(masks_.size());
  for (size_t b = 0; b < masks_.size(); ++b) occupied[b] = masks_[b] != 0;
  boxes_ = empty_boxes(occupied, bricks_);
}

size_t RayCaster::occupied_bricks() const {
  return size_t(std::count_if(masks_.begin(), masks_.end(), [](uint64_t m) { return m != 0; }));
}

namespace {

// Per-axis walk constants of one ray in grid units.
struct Axis {
  double o, d, inv_d, t_delta;  // origin, direction, 1 / direction, |1 / direction|
  int step;                     // -1, 0 or +1
  int n;                        // cells (or bricks) along the axis

  explicit Axis(double origin, double direction, int cells)
      : o(origin), d(direction), step(direction > 0.0 ? 1 : (direction < 0.0 ? -1 : 0)), n(cells) {
    inv_d = step != 0 ? 1.0 / d : kInf;
    t_delta = std::abs(inv_d);
  }
  // Parameter at which the ray leaves cell c of size `size` along this axis.
  double leave(int c, int size) const {
    return step != 0 ? ((c + (step > 0)) * size - o) * inv_d : kInf;
  }
  // Parameter at which the ray crosses the boundary `plane` (in cells of `size`).
  double cross(int plane, int size) const { return step != 0 ? (plane * size - o) * inv_d : kInf; }
};

// Selects the axis of the smallest exit parameter without branches (the axis a ray steps along
// next is unpredictable): mx, my, mz are exclusive, ties go to x, then y.
struct NextAxis {
  bool x, y, z;
  NextAxis(double tx, double ty, double tz)
      : x(tx <= ty && tx <= tz), y(!x && ty <= tz), z(!x && !y) {}
  double pick(double tx, double ty, double tz) const { return x ? tx : (y ? ty : tz); }
  int index() const { return x ? 0 : (y ? 1 : 2); }
};

}  // namespace

double RayCaster::cast(const Vec3& origin_m, const Vec3& direction, double max_range_m) const {
  // Grid units: voxel (i, j, k) spans [i, i+1) x [j, j+1) x [k, k+1); brick b spans 4 b ... 4 b
  // + 4.
  const double inv_res = 1.0 / resolution_m_;
  const Vec3 o = (origin_m - origin_m_) * inv_res;
  const Axis X(o.x(), direction.x(), bricks_.x()), Y(o.y(), direction.y(), bricks_.y()),
      Z(o.z(), direction.z(), bricks_.z());
  double t, t_exit;
  if (!clip_to_box(o, direction, Vec3(X.inv_d, Y.inv_d, Z.inv_d), dims_.cast<double>(), t, t_exit))
    return kInf;
  t_exit = std::min(t_exit, max_range_m * inv_res);
  if (t > t_exit) return kInf;

  // Coarse walk state: the current brick and the ray parameters at which it leaves it.
  int bx, by, bz;
  double nx, ny, nz;
  auto start_brick = [&](double t_start) {
    constexpr double kInvBrick = 1.0 / kBrick;
    bx = cell_index((X.o + t_start * X.d) * kInvBrick, X.n - 1);
    by = cell_index((Y.o + t_start * Y.d) * kInvBrick, Y.n - 1);
    bz = cell_index((Z.o + t_start * Z.d) * kInvBrick, Z.n - 1);
    nx = X.leave(bx, kBrick);
    ny = Y.leave(by, kBrick);
    nz = Z.leave(bz, kBrick);
  };
  start_brick(t);
  while (true) {
    const size_t b = (size_t(bz) * bricks_.y() + size_t(by)) * bricks_.x() + size_t(bx);
    const EmptyBox& box = boxes_[b];
    int exit_axis = -1;
    if (box.leap) {
      // Leap to where the ray leaves the empty box, then restart the walk there.
      auto face = [&](const Axis& A, int c, int axis) {
        return A.cross(A.step > 0 ? c + box.reach[2 * axis + 1] + 1 : c - box.reach[2 * axis],
                       kBrick);
      };
      t = std::max(t, std::min({face(X, bx, 0), face(Y, by, 1), face(Z, bz, 2)}));
      if (t > t_exit) return kInf;
      const int px = bx, py = by, pz = bz;
      start_brick(t + 1e-9);  // just past the box's face
      if (bx != px || by != py || bz != pz) continue;
      // Rounding left the ray in the same brick (a grazing ray): take a plain coarse step.
    } else if (masks_[b] != 0) {
      // Fine walk through the brick's voxels from parameter t, all state in registers.
      const uint64_t mask = masks_[b];
      const int lx = bx * kBrick, ly = by * kBrick, lz = bz * kBrick;
      int cx = std::clamp(static_cast<int>(X.o + t * X.d), lx, lx + kBrick - 1);
      int cy = std::clamp(static_cast<int>(Y.o + t * Y.d), ly, ly + kBrick - 1);
      int cz = std::clamp(static_cast<int>(Z.o + t * Z.d), lz, lz + kBrick - 1);
      double tx = X.leave(cx, 1), ty = Y.leave(cy, 1), tz = Z.leave(cz, 1);
      while (true) {
        if ((mask >> (((cz & 3) << 4) | ((cy & 3) << 2) | (cx & 3))) & 1u) return t * resolution_m_;
        const NextAxis m(tx, ty, tz);
        t = m.pick(tx, ty, tz);
        if (t > t_exit) return kInf;
        cx += m.x ? X.step : 0;
        cy += m.y ? Y.step : 0;
        cz += m.z ? Z.step : 0;
        if (unsigned(cx - lx) >= unsigned(kBrick) || unsigned(cy - ly) >= unsigned(kBrick) ||
            unsigned(cz - lz) >= unsigned(kBrick)) {
          exit_axis = m.index();
          break;
        }
        tx += m.x ? X.t_delta : 0.0;
        ty += m.y ? Y.t_delta : 0.0;
        tz += m.z ? Z.t_delta : 0.0;
      }
    }
    // Next brick: across the face the fine walk left through, else the nearest face.
    const NextAxis nearest(nx, ny, nz);
    const bool sx = exit_axis >= 0 ? exit_axis == 0 : nearest.x;
    const bool sy = exit_axis >= 0 ? exit_axis == 1 : nearest.y;
    const bool sz = !sx && !sy;
    t = std::max(t, sx ? nx : (sy ? ny : nz));
    if (t > t_exit) return kInf;
    bx += sx ? X.step : 0;
    by += sy ? Y.step : 0;
    bz += sz ? Z.step : 0;
    if (unsigned(bx) >= unsigned(X.n) || unsigned(by) >= unsigned(Y.n) ||
        unsigned(bz) >= unsigned(Z.n))
      return kInf;
    nx += sx ? X.t_delta * kBrick : 0.0;
    ny += sy ? Y.t_delta * kBrick : 0.0;
    nz += sz ? Z.t_delta * kBrick : 0.0;
  }
}

double RayCaster::cast(const Vec3& origin_m, const Vec3& direction, double max_range_m,
                       Vec3& hit_m) const {
  const double r = cast(origin_m, direction, max_range_m);
  if (std::isfinite(r)) hit_m = origin_m + r * direction;
  return r;
}

RayHits RayCaster::cast_rays(const PointsRef& origins_m, const PointsRef& directions,
                             double max_range_m) const {
  return cast_batch(
      origins_m, directions, max_range_m,
      [&](const Vec3& o, const Vec3& d, Vec3& hit) { return cast(o, d, max_range_m, hit); });
}

}  // namespace dronument
