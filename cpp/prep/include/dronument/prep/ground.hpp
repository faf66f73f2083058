// SPDX-License-Identifier: BSD-3-Clause
// Ground plane of a survey and ground injection (paper, "Global Map"): the floor is assumed
// cavity-free, so holes in it (occlusion shadows of pews, pillars, tripods) are filled.
#pragma once

#include <cstdint>

#include "dronument/core/types.hpp"

namespace dronument {

/// The plane normal . p = offset, normal of unit length pointing up (z > 0).
struct Plane {
  Vec3 normal = Vec3::UnitZ();
  double offset = 0.0;
  double signed_distance(const Vec3& p) const { return normal.dot(p) - offset; }
  /// z of the plane above (x, y).
  double z_at(double x, double y) const {
    return (offset - normal.x() * x - normal.y() * y) / normal.z();
  }
};

struct GroundFitParams {
  double band_m = 0.5;             ///< candidates: points within this of the lowest level
  double lowest_quantile = 0.002;  ///< the lowest level is this quantile of z (robust to outliers)
  double inlier_m = 0.05;          ///< RANSAC inlier distance
  double max_tilt_deg = 10.0;      ///< the floor's normal may tilt this far from +z
  int iterations = 500;
  double min_inlier_fraction = 0.3;  ///< of the candidates, else there is no floor
};

struct GroundFit {
  Plane plane;
  size_t candidates = 0;
  size_t inliers = 0;
  double rms_m = 0.0;  ///< inliers' distance to the plane
};

/// RANSAC plane fit (PCL) to the undermost points, refined by least squares on the inliers.
/// Throws std::invalid_argument naming the problem when the survey has no floor to fit.
GroundFit fit_ground_plane(const PointsRef& p_map, const GroundFitParams& params = {});

/// Points of `plane`, one per cell of `spacing_m`, wherever the building's footprint has no
/// surveyed point within `tolerance_m` of the plane. The footprint is every column of cells
/// enclosed by the survey's points seen from above (not reachable from outside the survey's
/// bounds through empty columns).
Points ground_fill(const PointsRef& p_map, const Plane& plane, double spacing_m,
                   double tolerance_m);

}  // namespace dronument
