// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/refinement/vertical.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "dronument/core/check.hpp"

namespace dronument {

namespace {

int64_t voxel_key(const Vec3& p, double inv) {
  // Offset so that keys grow with z inside a column (no wrap at zero) for |coordinate| < 2^20
  // voxels.
  constexpr int64_t kOffset = int64_t(1) << 20, kMask = 0x1fffff;
  const int64_t x = (int64_t(std::floor(p.x() * inv)) + kOffset) & kMask;
  const int64_t y = (int64_t(std::floor(p.y() * inv)) + kOffset) & kMask;
  const int64_t z = (int64_t(std::floor(p.z() * inv)) + kOffset) & kMask;
  return (x << 42) | (y << 21) | z;
}

}  // namespace

SurfacePoints::SurfacePoints(const PointsRef& points_map, double voxel_m)
    : voxel_m_(voxel_m), points_(points_map) {
  require(voxel_m > 0, "surface points: voxel_m must be positive");
  const double inv = 1.0 / voxel_m;
  std::vector<std::pair<int64_t, int32_t>> keyed(size_t(points_.rows()));
  for (Eigen::Index i = 0; i < points_.rows(); ++i)
    keyed[size_t(i)] = {voxel_key(points_.row(i).transpose(), inv), int32_t(i)};
  std::sort(keyed.begin(), keyed.end());
  keys_.resize(keyed.size());
  order_.resize(keyed.size());
  for (size_t k = 0; k < keyed.size(); ++k) {
    keys_[k] = keyed[k].first;
    order_[k] = keyed[k].second;
  }
}

double SurfacePoints::refine(const Vec3& origin, const Vec3& axis, double coarse_range_m,
                             double radius_m) const {
  if (order_.empty() || !std::isfinite(coarse_range_m)) return coarse_range_m;
  const double inv = 1.0 / voxel_m_;
  const Vec3 hit = origin + coarse_range_m * axis;
  double along[128];
  int n = 0;
  // Keys order voxels by column (x, y) then z: the three heights of a column are one run.
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const int64_t lo = voxel_key(hit + voxel_m_ * Vec3(dx, dy, -1), inv);
      const int64_t hi = voxel_key(hit + voxel_m_ * Vec3(dx, dy, 1), inv);
      if (hi < lo) continue;  // the column wraps the key range: skip it
      for (auto it = std::lower_bound(keys_.begin(), keys_.end(), lo);
           it != keys_.end() && *it <= hi && n < 128; ++it) {
        const Vec3 d = points_.row(order_[size_t(it - keys_.begin())]).transpose() - origin;
        const double a = d.dot(axis);
        if ((d - a * axis).squaredNorm() <= radius_m * radius_m &&
            std::abs(a - coarse_range_m) <= 1.5 * voxel_m_) {
          along[n++] = a;
        }
      }
    }
  }
  if (n == 0) return coarse_range_m;
  std::nth_element(along, along + n / 2, along + n);
  return along[n / 2];
}

namespace {

// The map's range along `axis`: the median of five parallel casts (the axis and four around it
// at `spread` metres), so that a hole in a sparsely surveyed ceiling does not let the range
// through to whatever lies behind it.
double map_range(const RayCaster& caster, const Vec3& origin, const Vec3& axis, double max_range_m,
                 double spread) {
  const Vec3 u = axis.unitOrthogonal(), v = axis.cross(u);
  double r[5] = {caster.cast(origin, axis, max_range_m),
                 caster.cast(origin + spread * u, axis, max_range_m),
                 caster.cast(origin - spread * u, axis, max_range_m),
                 caster.cast(origin + spread * v, axis, max_range_m),
                 caster.cast(origin - spread * v, axis, max_range_m)};
  if (spread <= 0) return r[0];
  std::nth_element(r, r + 2, r + 5);
  return r[2];
}

}  // namespace

VerticalResult estimate_z(const RayCaster& caster, const Vec3& p_pred_map, const Vec3& offset_down,
                          const Vec3& axis_down, double range_down_m, const Vec3& offset_up,
                          const Vec3& axis_up, double range_up_m, const VerticalParams& params,
                          const SurfacePoints* surface) {
  VerticalResult out;
  out.z_m = p_pred_map.z();
  const double bias = params.voxel_offset * caster.resolution_m();
  double z = p_pred_map.z();
  for (int iteration = 0; iteration < 3; ++iteration) {
    const Vec3 p(p_pred_map.x(), p_pred_map.y(), z);
    double num = 0.0, den = 0.0;
    bool down_ok = false, up_ok = false;
    out.obstacle_below = false;
    // Down: a longer reading than the map's means the vehicle is higher (axis z < 0).
    if (std::isfinite(range_down_m) && axis_down.z() < -0.5) {
      const double m =
          map_range(caster, p + offset_down, axis_down, params.max_range_m, params.ray_spread_m);
      out.map_down_m = surface && std::isfinite(m) ? surface->refine(p + offset_down, axis_down,
                                                                     m + bias, params.ray_spread_m)
                                                   : m + bias;
      if (std::isfinite(m)) {
        const double r = range_down_m - out.map_down_m;
        if (r < -params.obstacle_gate_m) {
          out.obstacle_below = true;  // something under the vehicle that the map lacks
        } else if (std::abs(r) <= params.gate_m) {
          const double c = -axis_down.z();
          num += c * c * (z + c * r);
          den += c * c;
          down_ok = true;
        }
      }
    }
    if (std::isfinite(range_up_m) && axis_up.z() > 0.5) {
      const double m =
          map_range(caster, p + offset_up, axis_up, params.max_range_m, params.ray_spread_m);
      out.map_up_m = surface && std::isfinite(m)
                         ? surface->refine(p + offset_up, axis_up, m + bias, params.ray_spread_m)
                         : m + bias;
      if (std::isfinite(m)) {
        const double r = range_up_m - out.map_up_m;
        if (std::abs(r) <= params.gate_m) {
          const double c = axis_up.z();
          num += c * c * (z - c * r);
          den += c * c;
          up_ok = true;
        }
      }
    }
    if (den == 0.0 && iteration == 0 && std::isfinite(range_down_m) && std::isfinite(range_up_m) &&
        std::isfinite(out.map_down_m) && std::isfinite(out.map_up_m) && axis_down.z() < -0.5 &&
        axis_up.z() > 0.5) {
      // Both readings disagree with the map at the predicted height, but they may agree with
      // each other at another height (the prediction is off): take that height and check it.
      const double z_down = z + (-axis_down.z()) * (range_down_m - out.map_down_m);
      const double z_up = z - axis_up.z() * (range_up_m - out.map_up_m);
      if (std::abs(z_down - z_up) <= params.agree_m) {
        z = 0.5 * (z_down + z_up);
        continue;
      }
    }
    if (den == 0.0) {
      out.status = VerticalStatus::kPropagated;
      out.z_m = p_pred_map.z();
      return out;
    }
    z = num / den;
    out.z_m = z;
    out.status = down_ok && up_ok ? VerticalStatus::kBoth
                 : down_ok        ? VerticalStatus::kDown
                                  : VerticalStatus::kUp;
  }
  return out;
}

}  // namespace dronument
