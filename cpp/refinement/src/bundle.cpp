// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/refinement/bundle.hpp"

#include <algorithm>
#include <cmath>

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
    const int64_t key = int64_t((uint64_t(ix) << 32) ^ (uint64_t(iy) & 0xffffffffu));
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

}  // namespace dronument
