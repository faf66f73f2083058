// SPDX-License-Identifier: BSD-3-Clause
// The batch loop shared by every ray caster: checks, shared or per-ray origins, result arrays.
#pragma once

#include <cmath>
#include <limits>

#include "dronument/core/check.hpp"
#include "dronument/core/types.hpp"

namespace dronument {

/// Runs `cast_one(origin, unit_direction, hit&) -> range` (+inf without a hit, the hit point
/// written otherwise) over a checked batch of rays.
template <typename CastOne>
RayHits cast_batch(const PointsRef& origins_m, const PointsRef& directions, double max_range_m,
                   CastOne&& cast_one) {
  const Eigen::Index n = check_rays(origins_m, directions, max_range_m);
  const bool shared_origin = origins_m.rows() == 1;
  RayHits hits;
  hits.range_m.resize(n);
  hits.hit_map.resize(n, 3);
  constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  for (Eigen::Index i = 0; i < n; ++i) {
    const Vec3 o = origins_m.row(shared_origin ? 0 : i).transpose();
    const Vec3 d = directions.row(i).transpose().normalized();
    Vec3 hit(kNaN, kNaN, kNaN);
    hits.range_m[i] = cast_one(o, d, hit);
    hits.hit_map.row(i) = hit.transpose();
  }
  return hits;
}

}  // namespace dronument
