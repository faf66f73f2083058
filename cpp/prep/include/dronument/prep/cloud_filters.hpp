// SPDX-License-Identifier: BSD-3-Clause
// The survey filter chain (paper, "Global Map"): voxel averaging, median filter, statistical
// outlier removal and uniform sampling, for clouds of millions of points.
#pragma once

#include <cstdint>

#include "dronument/core/types.hpp"

namespace dronument {

/// Points averaged per voxel of `voxel_m`, separately for each label (a scanner station), so
/// the result keeps one label per point. Deterministic: output sorted by (label, voxel).
struct LabelledPoints {
  Points points;
  IndexVector labels;
};
LabelledPoints voxel_average(const PointsRef& p, const Eigen::Ref<const IndexVector>& labels,
                             double voxel_m);

/// The k nearest neighbours of every point (the point itself first), from a k-d tree.
struct Neighbours {
  Eigen::Matrix<uint32_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> index;    ///< N x k
  Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> distance_m;  ///< N x k
};
Neighbours nearest_neighbours(const PointsRef& p, int k);

/// Median filter: each point moves to the per-axis median of its neighbourhood, which
/// removes range noise across a surface while keeping edges.
Points median_filter(const PointsRef& p, const Neighbours& nn);

/// Statistical outlier removal: true for points whose mean distance to their neighbours is
/// at most mean + std_ratio * standard deviation over the cloud.
MaskVector statistical_inliers(const Neighbours& nn, double std_ratio);

/// Uniform sampling: per voxel of `voxel_m`, the index of the point nearest the voxel centre
/// (a real measured point, not an average), in voxel order.
IndexVector uniform_sample(const PointsRef& p, double voxel_m);

}  // namespace dronument
