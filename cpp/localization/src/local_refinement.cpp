// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/localization/local_refinement.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "dronument/core/check.hpp"

namespace dronument {

std::vector<int> scan_returns(const std::vector<float>& range_m, const BundleParams& params) {
  const int n = int(range_m.size());
  auto usable = [&](int i) {
    const double r = range_m[size_t(i)];
    return std::isfinite(r) && r >= params.min_range_m && r <= params.max_range_m;
  };
  std::vector<int> out;
  out.reserve(size_t(n));
  for (int i = 0; i < n; ++i) {
    if (!usable(i)) continue;
    const double r = range_m[size_t(i)], lim = params.outlier_jump_m + 0.02 * r;
    const bool near_prev = i > 0 && usable(i - 1) && std::abs(range_m[size_t(i - 1)] - r) <= lim;
    const bool near_next =
        i + 1 < n && usable(i + 1) && std::abs(range_m[size_t(i + 1)] - r) <= lim;
    if (near_prev || near_next) out.push_back(i);
  }
  return out;
}

ScanBundle::ScanBundle(const BundleParams& params) : params_(params) {
  require(params.scans >= 1 && params.voxel_m >= 0 && params.outlier_jump_m > 0 &&
              params.max_range_m > params.min_range_m && params.noise_floor_m > 0 &&
              params.noise_fraction >= 0,
          "bundle settings: need scans >= 1, voxel_m >= 0, outlier_jump_m > 0, max_range_m > "
          "min_range_m, "
          "noise_floor_m > 0, noise_fraction >= 0");
}

void ScanBundle::add(std::vector<Vec3> p_odom, std::vector<float> range_m) {
  require(p_odom.size() == range_m.size(), "scan bundle: one range per point");
  scans_.push_back(std::move(p_odom));
  ranges_.push_back(std::move(range_m));
  while (int(scans_.size()) > params_.scans) {
    scans_.pop_front();
    ranges_.pop_front();
  }
}

size_t ScanBundle::raw_points() const {
  size_t n = 0;
  for (const auto& s : scans_) n += s.size();
  return n;
}

std::vector<Vec2> voxel_sample(const std::vector<Vec2>& points, double voxel_m,
                               std::vector<double>* values) {
  if (voxel_m <= 0) return points;
  const bool with_values = values && !values->empty();
  // Open addressing over the squares' keys; output in order of first appearance.
  size_t capacity = 16;
  int bits = 4;
  while (capacity < 2 * points.size()) {
    capacity *= 2;
    ++bits;
  }
  std::vector<int64_t> keys(capacity);
  std::vector<int32_t> slot(capacity, -1);
  std::vector<Vec2> sum;
  std::vector<double> vsum;
  std::vector<int32_t> count;
  const double inv = 1.0 / voxel_m;
  for (size_t i = 0; i < points.size(); ++i) {
    const int64_t ix = int64_t(std::floor(points[i].x() * inv)),
                  iy = int64_t(std::floor(points[i].y() * inv));
    const int64_t key = (ix << 32) ^ (iy & 0xffffffff);
    size_t h = size_t((uint64_t(key) * 0x9E3779B97F4A7C15ull) >> (64 - bits));  // Fibonacci hashing
    while (slot[h] >= 0 && keys[h] != key) h = (h + 1) & (capacity - 1);
    if (slot[h] < 0) {
      keys[h] = key;
      slot[h] = int32_t(sum.size());
      sum.push_back(Vec2::Zero());
      vsum.push_back(0.0);
      count.push_back(0);
    }
    const size_t k = size_t(slot[h]);
    sum[k] += points[i];
    if (with_values) vsum[k] += (*values)[i];
    ++count[k];
  }
  std::vector<Vec2> out(sum.size());
  for (size_t k = 0; k < sum.size(); ++k) out[k] = sum[k] / double(count[k]);
  if (with_values) {
    for (size_t k = 0; k < sum.size(); ++k) vsum[k] /= double(count[k]);
    values->swap(vsum);
  }
  return out;
}

void ScanBundle::reference(const Pose4& odom_ref, std::vector<Vec2>& points,
                           std::vector<double>& weights) const {
  const Pose4 inv = odom_ref.inverse();
  const double c = std::cos(inv.yaw), s = std::sin(inv.yaw);
  std::vector<Vec2> flat;
  std::vector<double> range;
  flat.reserve(raw_points());
  range.reserve(raw_points());
  for (size_t k = 0; k < scans_.size(); ++k) {
    for (size_t i = 0; i < scans_[k].size(); ++i) {
      const Vec3& q = scans_[k][i];
      flat.emplace_back(inv.p.x() + c * q.x() - s * q.y(), inv.p.y() + s * q.x() + c * q.y());
      range.push_back(ranges_[k][i]);
    }
  }
  points = voxel_sample(flat, params_.voxel_m, &range);
  weights.resize(points.size());
  const double f2 = params_.noise_fraction * params_.noise_fraction,
               s2 = params_.noise_floor_m * params_.noise_floor_m;
  for (size_t i = 0; i < points.size(); ++i) weights[i] = 1.0 / (s2 + f2 * range[i] * range[i]);
}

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
