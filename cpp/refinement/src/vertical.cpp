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

// The map's side of the vertical estimate: ranges along a rangefinder's axis.
struct MapRanges {
  const RayCaster& caster;
  const SurfacePoints* surface;
  const VerticalParams& params;
  double bias;  // map ranges end this far inside the hit voxel

  // The range from `origin` along `axis`, refined to the survey points; `hit` is false when the
  // casts met nothing within max_range_m.
  double along(const Vec3& origin, const Vec3& axis, bool& hit) const {
    const double m = map_range(caster, origin, axis, params.max_range_m, params.ray_spread_m);
    hit = std::isfinite(m);
    return surface && hit ? surface->refine(origin, axis, m + bias, params.ray_spread_m) : m + bias;
  }
};

// The alpha-weighted least squares of the heights the readings imply: sum c^2 z_i / sum c^2,
// c the vertical component of a sensor's axis.
struct HeightFit {
  double num = 0.0, den = 0.0;
  void add(double c, double z_i) {
    num += c * c * z_i;
    den += c * c;
  }
};

// Down: a longer reading than the map's means the vehicle is higher (axis z < 0); one shorter by
// more than obstacle_gate_m is something under the vehicle that the map lacks. True when the
// reading passes the gate and joins the fit.
bool fit_down(const MapRanges& map, const Vec3& p, const Vec3& offset, const Vec3& axis,
              double range_m, double z, VerticalResult& out, HeightFit& fit) {
  bool hit = false;
  out.map_down_m = map.along(p + offset, axis, hit);
  if (!hit) return false;
  const double r = range_m - out.map_down_m;
  if (r < -map.params.obstacle_gate_m) {
    out.obstacle_below = true;
    return false;
  }
  if (!(std::abs(r) <= map.params.gate_m)) return false;
  const double c = -axis.z();
  fit.add(c, z + c * r);
  return true;
}

// Up: a longer reading than the map's means the vehicle is lower (axis z > 0).
bool fit_up(const MapRanges& map, const Vec3& p, const Vec3& offset, const Vec3& axis,
            double range_m, double z, VerticalResult& out, HeightFit& fit) {
  bool hit = false;
  out.map_up_m = map.along(p + offset, axis, hit);
  if (!hit) return false;
  const double r = range_m - out.map_up_m;
  if (!(std::abs(r) <= map.params.gate_m)) return false;
  const double c = axis.z();
  fit.add(c, z - c * r);
  return true;
}

// Both readings disagree with the map at the height z, but they may agree with each other at
// another height (the prediction is off): true and that height in `z_new` when they do.
bool agree_elsewhere(const VerticalResult& out, double z, const Vec3& axis_down,
                     double range_down_m, const Vec3& axis_up, double range_up_m,
                     const VerticalParams& params, double& z_new) {
  if (!(std::isfinite(range_down_m) && std::isfinite(range_up_m) && std::isfinite(out.map_down_m) &&
        std::isfinite(out.map_up_m) && axis_down.z() < -0.5 && axis_up.z() > 0.5))
    return false;
  const double z_down = z + (-axis_down.z()) * (range_down_m - out.map_down_m);
  const double z_up = z - axis_up.z() * (range_up_m - out.map_up_m);
  if (!(std::abs(z_down - z_up) <= params.agree_m)) return false;
  z_new = 0.5 * (z_down + z_up);
  return true;
}

}  // namespace

VerticalResult estimate_z(const RayCaster& caster, const Vec3& p_pred_map, const Vec3& offset_down,
                          const Vec3& axis_down, double range_down_m, const Vec3& offset_up,
                          const Vec3& axis_up, double range_up_m, const VerticalParams& params,
                          const SurfacePoints* surface) {
  const MapRanges map{caster, surface, params, params.voxel_offset * caster.resolution_m()};
  VerticalResult out;
  out.z_m = p_pred_map.z();
  double z = p_pred_map.z();
  for (int iteration = 0; iteration < 3; ++iteration) {
    // Linearized around z: each valid reading implies a height, and the fit weighs them.
    const Vec3 p(p_pred_map.x(), p_pred_map.y(), z);
    HeightFit fit;
    out.obstacle_below = false;
    const bool down_ok = std::isfinite(range_down_m) && axis_down.z() < -0.5 &&
                         fit_down(map, p, offset_down, axis_down, range_down_m, z, out, fit);
    const bool up_ok = std::isfinite(range_up_m) && axis_up.z() > 0.5 &&
                       fit_up(map, p, offset_up, axis_up, range_up_m, z, out, fit);
    double z_new = 0.0;
    if (fit.den == 0.0 && iteration == 0 &&
        agree_elsewhere(out, z, axis_down, range_down_m, axis_up, range_up_m, params, z_new)) {
      z = z_new;  // take that height and check it
      continue;
    }
    if (fit.den == 0.0) {
      out.status = VerticalStatus::kPropagated;
      out.z_m = p_pred_map.z();
      return out;
    }
    z = fit.num / fit.den;
    out.z_m = z;
    out.status = down_ok && up_ok ? VerticalStatus::kBoth
                 : down_ok        ? VerticalStatus::kDown
                                  : VerticalStatus::kUp;
  }
  return out;
}

}  // namespace dronument
