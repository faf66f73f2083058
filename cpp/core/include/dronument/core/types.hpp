// SPDX-License-Identifier: BSD-3-Clause
// Shared Eigen types. N x 3 arrays are row-major so they cross to NumPy without copies.
#pragma once

#include <cstdint>

#include <Eigen/Core>

namespace dronument {

using Vec3 = Eigen::Vector3d;
using Vec3i = Eigen::Vector3i;
/// N x 3 points or directions, one row each, metres.
using Points = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using PointsRef = Eigen::Ref<const Points>;
using VecX = Eigen::VectorXd;
/// One index (a station, a label) per point.
using IndexVector = Eigen::Matrix<int32_t, Eigen::Dynamic, 1>;
/// One flag per point.
using MaskVector = Eigen::Matrix<bool, Eigen::Dynamic, 1>;

/// Axis-aligned box in metres.
struct Aabb {
  Vec3 min = Vec3::Constant(0.0);
  Vec3 max = Vec3::Constant(0.0);

  bool empty() const { return (max.array() < min.array()).any(); }
  Vec3 center() const { return 0.5 * (min + max); }
  Vec3 size() const { return max - min; }
  void extend(const Vec3& p) {
    min = min.cwiseMin(p);
    max = max.cwiseMax(p);
  }
  void extend(const Aabb& b) {
    min = min.cwiseMin(b.min);
    max = max.cwiseMax(b.max);
  }
  static Aabb inverted() {
    constexpr double kInf = 1e300;
    return {Vec3::Constant(kInf), Vec3::Constant(-kInf)};
  }
};

/// Result of a batch of ray casts: one range per ray (inf where nothing was hit within range).
struct RayHits {
  VecX range_m;
  Points hit_map;  ///< hit points (NaN rows where nothing was hit)
};

}  // namespace dronument
