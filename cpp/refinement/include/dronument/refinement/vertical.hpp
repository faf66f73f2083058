// SPDX-License-Identifier: BSD-3-Clause
// The vertical estimate of the paper's local refinement: the height from the up and down
// rangefinders against ray casts in the map, refined to the survey points.
#pragma once

#include <cstdint>
#include <vector>

#include "dronument/core/types.hpp"
#include "dronument/map/ray_caster.hpp"

namespace dronument {

struct VerticalParams {
  double interval_s = 0.02;  ///< estimate period (the median filter spans 5 readings anyway)
  double obstacle_gate_m =
      0.15;                      ///< down reading this much shorter than the map: an obstacle below
  double gate_m = 0.2;           ///< any larger discrepancy from the map: the reading is invalid
  double sigma_m = 0.03;         ///< standard deviation of the z measurement
  double sigma_up_only_m = 0.1;  ///< ... when only the up reading is valid
  int stuck_readings = 20;       ///< this many identical readings in a row: a stuck sensor
  double max_range_m = 40.0;     ///< map ray casts go this far
  double voxel_offset = 0.5;     ///< map ranges end this fraction of a voxel inside the hit voxel
  double reacquire_after_s = 0.3;  ///< no valid estimate this long: search for a height where ...
  double reacquire_gate_m = 1.0;   ///< ... both readings fit, this far from the prediction
  double agree_m = 0.1;            ///< both readings rejected but agreeing this well: a new height
  double ray_spread_m =
      0.06;  ///< map ranges: median of 5 parallel rays this far apart (0: one ray)
};

enum class VerticalStatus { kBoth = 0, kDown = 1, kUp = 2, kPropagated = 3 };

struct VerticalResult {
  double z_m = 0.0;
  VerticalStatus status = VerticalStatus::kPropagated;
  bool obstacle_below = false;  ///< the down reading was rejected as a dynamic obstacle
  double map_down_m = 0.0, map_up_m = 0.0;
};

/// The map's survey points bucketed by voxel: a ray's voxel hit is refined to the points
/// around it (voxels quantize a surface's position to their size; the points do not).
class SurfacePoints {
 public:
  SurfacePoints() = default;
  SurfacePoints(const PointsRef& points_map, double voxel_m);
  /// The distance along `axis` from `origin` to the surface near `coarse_range_m`: the median
  /// of the along-ray distances of the points within `radius_m` of the ray in the voxels around
  /// the coarse hit; `coarse_range_m` when there are none.
  double refine(const Vec3& origin, const Vec3& axis, double coarse_range_m, double radius_m) const;
  bool empty() const { return order_.empty(); }

 private:
  double voxel_m_ = 0.1;
  Points points_;
  std::vector<int64_t> keys_;   // sorted voxel keys, one per point
  std::vector<int32_t> order_;  // point index per sorted key
};

/// z* of the paper's alpha-weighted least squares at (x, y) of `p_pred_map`, linearized around
/// its z and iterated. `axis_*` are the sensors' unit directions and `offset_*` their positions
/// relative to the body origin, both levelled (tilt applied); NaN readings are invalid.
VerticalResult estimate_z(const RayCaster& caster, const Vec3& p_pred_map, const Vec3& offset_down,
                          const Vec3& axis_down, double range_down_m, const Vec3& offset_up,
                          const Vec3& axis_up, double range_up_m, const VerticalParams& params,
                          const SurfacePoints* surface = nullptr);

}  // namespace dronument
