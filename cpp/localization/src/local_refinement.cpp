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
  std::vector<std::pair<int64_t, int32_t>> keyed;
  keyed.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const int64_t ix = int64_t(std::floor(points[i].x() / voxel_m)),
                  iy = int64_t(std::floor(points[i].y() / voxel_m));
    keyed.emplace_back((ix << 32) ^ (iy & 0xffffffff), int32_t(i));
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<Vec2> out;
  std::vector<double> mean_values;
  const bool with_values = values && !values->empty();
  for (size_t a = 0; a < keyed.size();) {
    size_t b = a;
    Vec2 sum = Vec2::Zero();
    double vsum = 0.0;
    for (; b < keyed.size() && keyed[b].first == keyed[a].first; ++b) {
      sum += points[size_t(keyed[b].second)];
      if (with_values) vsum += (*values)[size_t(keyed[b].second)];
    }
    out.push_back(sum / double(b - a));
    if (with_values) mean_values.push_back(vsum / double(b - a));
    a = b;
  }
  if (with_values) values->swap(mean_values);
  return out;
}

void ScanBundle::reference(const Pose4& odom_ref, std::vector<Vec2>& points,
                           std::vector<double>& weights) const {
  const Pose4 inv = odom_ref.inverse();
  std::vector<Vec2> flat;
  std::vector<double> range;
  flat.reserve(raw_points());
  range.reserve(raw_points());
  for (size_t k = 0; k < scans_.size(); ++k) {
    for (size_t i = 0; i < scans_[k].size(); ++i) {
      flat.push_back(inv.apply(scans_[k][i]).head<2>());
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
                          const Vec3& axis_up, double range_up_m, const VerticalParams& params) {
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
      out.map_down_m = m + bias;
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
      out.map_up_m = m + bias;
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
