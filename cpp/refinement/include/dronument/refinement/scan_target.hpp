// SPDX-License-Identifier: BSD-3-Clause
// The ICP target of the paper's local refinement: Q = Q_pla \ Q_occ, the map points between two
// planes at +-d_pla around the lidar's scan plane, without those the sensor cannot see.
#pragma once

#include "dronument/core/types.hpp"
#include "dronument/map/occupancy_map.hpp"

namespace dronument {

struct TargetParams {
  double d_pla_m = 0.3;               ///< half thickness of the slab around the scan plane
  double max_range_m = 25.0;          ///< points farther from the sensor are left out
  double azimuth_step_rad = 0.004;    ///< z-buffer pixel width (about 0.23 degrees)
  double elevation_step_rad = 0.004;  ///< z-buffer pixel height
  double point_radius_m = 0.06;  ///< each map point covers a disc of this radius in the z-buffer
  double tolerance_m = 0.15;  ///< a point within this of the nearest surface in its pixel is seen
};

/// Indices (into `points_map`) of the points within +-d_pla of the plane through `origin_map`
/// with unit normal `normal_map`, and within max_range_m: Q_pla.
IndexVector slab_points(const PointsRef& points_map, const Vec3& origin_map, const Vec3& normal_map,
                        const TargetParams& params);

/// Which of the slab points `q_pla` the sensor at `origin_map` sees, by the z-buffer described
/// below (the points themselves are the only occluders). One flag per point.
MaskVector visible_mask(const PointsRef& q_pla, const Vec3& origin_map, const Vec3& normal_map,
                        const TargetParams& params);
/// The same by one OctoMap castRay per point (the reference).
MaskVector visible_mask_octomap(const OccupancyMap& map, const PointsRef& q_pla,
                                const Vec3& origin_map, const TargetParams& params);

/// Q = Q_pla \ Q_occ by a range-image z-buffer: the slab's points are splatted into an
/// azimuth x elevation image around the sensor (each keeping the nearest range per pixel), and a
/// point is visible when nothing in its pixel is nearer by more than tolerance_m. Occluders
/// are found among the slab's own points: a segment from the sensor to a slab point lies in the
/// slab. Returns indices into `points_map`.
IndexVector visible_target(const PointsRef& points_map, const Vec3& origin_map,
                           const Vec3& normal_map, const TargetParams& params);

/// The reference: one octree ray (OctoMap castRay) from the sensor towards each slab point; the
/// point is visible when the ray's first occupied voxel lies within tolerance_m of it (or no
/// occupied voxel lies before it).
IndexVector visible_target_octomap(const OccupancyMap& map, const PointsRef& points_map,
                                   const Vec3& origin_map, const Vec3& normal_map,
                                   const TargetParams& params);

}  // namespace dronument
