// SPDX-License-Identifier: BSD-3-Clause
// The reference set of the paper's local refinement: scan pre-processing and the scan bundle
// (the last K scans stitched by dead reckoning), levelled, voxel sampled and weighted.
#pragma once

#include <deque>
#include <vector>

#include "dronument/core/pose.hpp"

namespace dronument {

struct BundleParams {
  int scans = 3;          ///< K: scans in the bundle
  double voxel_m = 0.12;  ///< voxel sampling of the bundle (one point per square, their mean)
  double outlier_jump_m =
      0.3;  ///< a return this far (+2 % of range) from both neighbours is dropped
  double min_range_m = 0.15, max_range_m = 25.0;
  double noise_floor_m =
      0.01;  ///< weights 1 / (floor^2 + (fraction range)^2): the lidar's range noise
  double noise_fraction = 0.01;
};

/// Indices of a scan's usable returns: finite, within range, and not isolated (a return far
/// from both neighbouring beams, as dust and edge mixtures give, is an outlier).
std::vector<int> scan_returns(const std::vector<float>& range_m, const BundleParams& params);

/// The reference set P: the returns of the last K scans, each beam placed at its own time in the
/// (levelled) odometry frame.
class ScanBundle {
 public:
  explicit ScanBundle(const BundleParams& params = {});
  /// Adds one scan's points (odometry frame) and their ranges; the oldest scan leaves when K are
  /// held.
  void add(std::vector<Vec3> p_odom, std::vector<float> range_m);
  /// P in the heading frame of the odometry pose `odom_ref`, on the horizontal plane, voxel
  /// sampled, and one weight per point (the inverse range variance of the mean range).
  void reference(const Pose4& odom_ref, std::vector<Vec2>& points,
                 std::vector<double>& weights) const;
  size_t raw_points() const;
  size_t scans() const { return scans_.size(); }
  void clear() {
    scans_.clear();
    ranges_.clear();
  }

 private:
  BundleParams params_;
  std::deque<std::vector<Vec3>> scans_;
  std::deque<std::vector<float>> ranges_;
};

/// Voxel sampling on the plane: one point (the mean) per `voxel_m` square; `values` (one per
/// point, may be empty) are averaged alike.
std::vector<Vec2> voxel_sample(const std::vector<Vec2>& points, double voxel_m,
                               std::vector<double>* values = nullptr);

}  // namespace dronument
