// SPDX-License-Identifier: BSD-3-Clause
// The ICP baseline: PCL's IterativeClosestPoint on the same 2-D reference and target, with a
// 2-D (x, y, yaw) transformation estimate and PCL's median-distance, one-to-one and RANSAC
// correspondence rejectors configured from the same IcpParams.
#pragma once

#include <vector>

#include "dronument/refinement/icp2d.hpp"

namespace dronument {

/// Runs PCL's ICP from `guess`. The result's covariance is not estimated (identity); eps_m2 is
/// PCL's fitness score (mean squared distance of the final nearest neighbours within
/// max_correspondence_m).
IcpResult icp2d_pcl(const std::vector<Vec2>& reference, const std::vector<Vec2>& target,
                    const Pose2& guess, const IcpParams& params);

}  // namespace dronument
