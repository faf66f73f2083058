// SPDX-License-Identifier: BSD-3-Clause
// Lateral estimation of the local refinement: weighted point-to-point ICP of a levelled scan
// bundle against the target Q projected on the horizontal plane, with the paper's
// correspondence rejectors (median distance, one-to-one, RANSAC), point-to-line refinement
// steps and a covariance.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "dronument/core/pose.hpp"

namespace dronument {

struct IcpParams {
  int max_iterations = 30;
  double max_correspondence_m = 0.3;  ///< pairs farther apart are never formed
  double median_factor = 3.0;         ///< median rejector: drop pairs beyond factor x median ...
  double median_floor_m = 0.05;       ///< ... but never reject below this distance
  bool one_to_one = true;  ///< duplicate rejector: a target point pairs with one reference point
  bool ransac = true;      ///< RANSAC rejector over rigid 2-point hypotheses
  int ransac_iterations = 25;
  int ransac_sample = 100;  ///< hypotheses are scored on this many random pairs
  double ransac_threshold_m = 0.1;
  double kernel_m = 0.0;  ///< Cauchy weights w = 1 / (1 + (d / kernel)^2); <= 0: all 1
  /// Gauss-Newton point-to-line steps after the point-to-point iterations (0: none). Along a
  /// direction holding a share f of the largest information (a corridor closed by far walls) a
  /// point-to-point step recovers about f of the remaining error, so the iterations stop
  /// (step < translation_epsilon_m) about translation_epsilon_m / f short, near the guess, while
  /// the covariance claims the far walls' precision. The point-to-line cost, whose Hessian gives
  /// that covariance, is minimized for the pairs at hand in one step (a second step re-pairs,
  /// which mostly adds jitter to a closed-loop estimate).
  int point_to_line_steps = 1;
  /// Directions with less than this share of the largest information are degenerate: not moved
  /// (left at the guess; the covariance keeps them uncertain).
  double degenerate_ratio = 1e-6;
  double translation_epsilon_m = 1e-3;
  double rotation_epsilon_rad = 5e-4;
  int min_correspondences = 30;
  double min_inlier_share = 0.3;  ///< of the reference points, after rejection
  double covariance_inflation =
      2.0;  ///< factor on the point-to-line covariance (residuals are correlated)
  double covariance_floor_xy_m = 0.005;
  double covariance_floor_yaw_rad = 0.001;
  uint64_t seed = 1;
};

enum class IcpStatus { kOk = 0, kTooFewPoints = 1, kTooFewCorrespondences = 2, kNotConverged = 3 };

struct IcpResult {
  Pose2 pose = Pose2::Zero();  ///< map <- reference frame
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  double eps_m2 =
      std::numeric_limits<double>::quiet_NaN();  ///< mean square distance of the final pairs
  int iterations = 0;
  int correspondences = 0;    ///< final pairs after rejection
  double inlier_share = 0.0;  ///< correspondences / reference points
  IcpStatus status = IcpStatus::kTooFewPoints;
  bool valid() const { return status == IcpStatus::kOk; }
};

/// The target: 2-D points with normals, and a raster holding for each cell the point nearest
/// to its centre (out to `reach_m` from the points), so that a nearest-neighbour query is one
/// lookup, exact to within half a cell diagonal.
class IcpTarget {
 public:
  IcpTarget() = default;
  /// `cell_m` is the raster pitch; normals come from the points within `normal_radius_m`;
  /// queries find neighbours up to `reach_m` away.
  IcpTarget(std::vector<Vec2> points, double cell_m = 0.05, double normal_radius_m = 0.15,
            double reach_m = 0.5);

  /// Index of the point nearest to the centre of p's cell if it lies within max_distance_m of
  /// `p` (and its squared distance to p), or -1.
  int nearest(const Vec2& p, double max_distance_m, double& d2) const;
  const std::vector<Vec2>& points() const { return points_; }
  /// Unit normals; zero where too few neighbours define a line.
  const std::vector<Vec2>& normals() const { return normals_; }
  size_t size() const { return points_.size(); }
  bool empty() const { return points_.empty(); }

 private:
  void grow_raster(double reach_m);
  void estimate_normals(double radius_m);
  std::vector<Vec2> points_, normals_;
  double cell_m_ = 0.05, inv_cell_ = 20.0;
  Vec2 origin_ = Vec2::Zero();
  int nx_ = 0, ny_ = 0;
  std::vector<int32_t> nearest_;  // per raster cell: index of the nearest point, -1 beyond reach
};

inline int IcpTarget::nearest(const Vec2& p, double max_distance_m, double& d2) const {
  const double fx = (p.x() - origin_.x()) * inv_cell_, fy = (p.y() - origin_.y()) * inv_cell_;
  if (!(fx >= 0.0 && fy >= 0.0 && fx < double(nx_) && fy < double(ny_))) return -1;  // also NaN
  // The point nearest to the cell's centre: within half a cell diagonal of the exact answer.
  const int32_t j = nearest_[size_t(int(fy)) * size_t(nx_) + size_t(int(fx))];
  if (j < 0) return -1;
  const double d = (points_[size_t(j)] - p).squaredNorm();
  if (d > max_distance_m * max_distance_m) return -1;
  d2 = d;
  return j;
}

/// 3-D target points projected on the horizontal plane, one per `cell_m` square (their mean).
std::vector<Vec2> project_dedup(const std::vector<Eigen::Vector3d>& points, double cell_m);

/// Aligns `reference` (points in the frame to be estimated) to `target` from `guess`. The
/// optional `weights` (one per reference point, e.g. inverse range variances) multiply the
/// kernel weights of the point-to-point cost and weigh the covariance.
IcpResult icp2d(const std::vector<Vec2>& reference, const IcpTarget& target, const Pose2& guess,
                const IcpParams& params, const std::vector<double>* weights = nullptr);

/// The point-to-line covariance of a pose for given pairs: s^2 (sum w J^T J)^-1 with
/// J = n^T d(T p)/d(x, y, yaw), w the prior weights and s^2 the weighted residual variance,
/// times inflation, plus floors.
Eigen::Matrix3d icp_covariance(const std::vector<Vec2>& reference, const IcpTarget& target,
                               const Pose2& pose, const std::vector<std::pair<int, int>>& pairs,
                               const IcpParams& params,
                               const std::vector<double>* weights = nullptr);

}  // namespace dronument
