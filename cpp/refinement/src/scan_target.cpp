// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/refinement/scan_target.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <octomap/OcTree.h>
#include <Eigen/Geometry>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

void check(const PointsRef& points, const Vec3& origin, const Vec3& normal, const TargetParams& p) {
  require(points.rows() > 0, "target: the map has no points");
  require(origin.allFinite() && normal.allFinite() && normal.norm() > 1e-9,
          "target: sensor origin and plane normal must be finite, the normal non-zero");
  require(p.d_pla_m > 0 && p.max_range_m > 0 && p.azimuth_step_rad > 0 &&
              p.elevation_step_rad > 0 && p.point_radius_m >= 0 && p.tolerance_m >= 0,
          "target: d_pla_m, max_range_m and the pixel steps must be positive, radius and tolerance "
          ">= 0");
}

}  // namespace

IndexVector slab_points(const PointsRef& points_map, const Vec3& origin_map, const Vec3& normal_map,
                        const TargetParams& params) {
  check(points_map, origin_map, normal_map, params);
  const Vec3 n = normal_map.normalized();
  std::vector<int32_t> keep;
  const double r2 = params.max_range_m * params.max_range_m;
  for (Eigen::Index i = 0; i < points_map.rows(); ++i) {
    const Vec3 d = points_map.row(i).transpose() - origin_map;
    if (std::abs(n.dot(d)) <= params.d_pla_m && d.squaredNorm() <= r2) keep.push_back(int32_t(i));
  }
  return Eigen::Map<const IndexVector>(keep.data(), Eigen::Index(keep.size()));
}

MaskVector visible_mask(const PointsRef& q_pla, const Vec3& origin_map, const Vec3& normal_map,
                        const TargetParams& params) {
  MaskVector seen = MaskVector::Constant(q_pla.rows(), false);
  if (q_pla.rows() == 0) return seen;
  check(q_pla, origin_map, normal_map, params);
  // Sensor frame: z along the normal, x and y in the scan plane.
  const Vec3 z = normal_map.normalized();
  const Vec3 x = (std::abs(z.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY()).cross(z).normalized();
  const Vec3 y = z.cross(x);
  const int width = int(std::ceil(2.0 * M_PI / params.azimuth_step_rad));
  const double inv_az = 1.0 / params.azimuth_step_rad, inv_el = 1.0 / params.elevation_step_rad;
  struct Polar {
    float range;
    int u, v, du, dv;
  };
  std::vector<Polar> polar(size_t(q_pla.rows()));
  int v_lo = std::numeric_limits<int>::max(), v_hi = std::numeric_limits<int>::min();
  for (Eigen::Index k = 0; k < q_pla.rows(); ++k) {
    const Vec3 d = q_pla.row(k).transpose() - origin_map;
    const double px = x.dot(d), py = y.dot(d), pz = z.dot(d);
    const double h2 = px * px + py * py, horizontal = std::max(std::sqrt(h2), 1e-3);
    const double range = std::max(std::sqrt(h2 + pz * pz), 1e-3);
    // Rows are uniform in tan(elevation) (one division instead of an arc tangent); the disc of
    // the point spans about point_radius / range radians, 1 / cos(elevation) times more in azimuth.
    const double tan_elevation = std::clamp(pz / horizontal, -3.0, 3.0),
                 angular = params.point_radius_m / range;
    Polar& p = polar[size_t(k)];
    p.range = float(range);
    p.u = int((std::atan2(py, px) + M_PI) * inv_az) % width;
    p.v = int(std::floor(tan_elevation * inv_el));
    p.du = std::min(int(angular * inv_az * range / horizontal), width / 2);
    p.dv = int(angular * inv_el * (1.0 + tan_elevation * tan_elevation));
    v_lo = std::min(v_lo, p.v - p.dv);
    v_hi = std::max(v_hi, p.v + p.dv);
  }
  // Only the elevation rows the slab covers.
  const int rows = v_hi - v_lo + 1;
  std::vector<float> zbuf(size_t(width) * size_t(rows), std::numeric_limits<float>::infinity());
  for (const Polar& p : polar) {
    for (int j = p.v - p.dv; j <= p.v + p.dv; ++j) {
      float* row = zbuf.data() + size_t(j - v_lo) * size_t(width);
      for (int i = p.u - p.du; i <= p.u + p.du; ++i) {
        float& cell = row[i < 0 ? i + width : (i >= width ? i - width : i)];
        cell = std::min(cell, p.range);
      }
    }
  }
  for (size_t k = 0; k < polar.size(); ++k) {
    const Polar& p = polar[k];
    seen[Eigen::Index(k)] = p.range <= zbuf[size_t(p.v - v_lo) * size_t(width) + size_t(p.u)] +
                                           float(params.tolerance_m);
  }
  return seen;
}

MaskVector visible_mask_octomap(const OccupancyMap& map, const PointsRef& q_pla,
                                const Vec3& origin_map, const TargetParams& params) {
  require(origin_map.allFinite(), "target: the sensor origin must be finite");
  const octomap::OcTree& tree = map.tree();
  const octomap::point3d o(float(origin_map.x()), float(origin_map.y()), float(origin_map.z()));
  MaskVector seen = MaskVector::Constant(q_pla.rows(), false);
  for (Eigen::Index k = 0; k < q_pla.rows(); ++k) {
    const Vec3 d = q_pla.row(k).transpose() - origin_map;
    const double range = d.norm();
    if (range < 1e-6) continue;
    const Vec3 u = d / range;
    octomap::point3d end;
    const bool hit = tree.castRay(o, octomap::point3d(float(u.x()), float(u.y()), float(u.z())),
                                  end, true, range + params.tolerance_m);
    seen[k] =
        !hit || (Vec3(end.x(), end.y(), end.z()) - origin_map).norm() >= range - params.tolerance_m;
  }
  return seen;
}

namespace {

IndexVector select(const IndexVector& slab, const MaskVector& seen) {
  std::vector<int32_t> keep;
  for (Eigen::Index k = 0; k < slab.size(); ++k) {
    if (seen[k]) keep.push_back(slab[k]);
  }
  return Eigen::Map<const IndexVector>(keep.data(), Eigen::Index(keep.size()));
}

Points gather(const PointsRef& points, const IndexVector& index) {
  Points out(index.size(), 3);
  for (Eigen::Index k = 0; k < index.size(); ++k) out.row(k) = points.row(index[k]);
  return out;
}

}  // namespace

IndexVector visible_target(const PointsRef& points_map, const Vec3& origin_map,
                           const Vec3& normal_map, const TargetParams& params) {
  const IndexVector slab = slab_points(points_map, origin_map, normal_map, params);
  return select(slab, visible_mask(gather(points_map, slab), origin_map, normal_map, params));
}

IndexVector visible_target_octomap(const OccupancyMap& map, const PointsRef& points_map,
                                   const Vec3& origin_map, const Vec3& normal_map,
                                   const TargetParams& params) {
  const IndexVector slab = slab_points(points_map, origin_map, normal_map, params);
  return select(slab, visible_mask_octomap(map, gather(points_map, slab), origin_map, params));
}

}  // namespace dronument
