// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/baselines/pcl_icp.hpp"

#include <cmath>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/registration/correspondence_rejection_median_distance.h>
#include <pcl/registration/correspondence_rejection_one_to_one.h>
#include <pcl/registration/correspondence_rejection_sample_consensus.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/transformation_estimation_2D.h>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

// Exposes the number of final correspondences.
class Icp : public pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> {
 public:
  size_t pairs() const { return correspondences_ ? correspondences_->size() : 0; }
  int iterations() const { return nr_iterations_; }
};

}  // namespace

IcpResult icp2d_pcl(const std::vector<Vec2>& reference, const std::vector<Vec2>& target,
                    const Pose2& guess, const IcpParams& params) {
  using Cloud = pcl::PointCloud<pcl::PointXYZ>;
  require(guess.allFinite(), "PCL ICP: the initial guess must be finite");
  IcpResult res;
  res.pose = guess;
  if (int(reference.size()) < params.min_correspondences || target.size() < 3) return res;
  // Both clouds relative to the guess's position, in float: PCL works in single precision.
  const Vec2 centre = guess.head<2>();
  Cloud::Ptr source(new Cloud), goal(new Cloud);
  source->reserve(reference.size());
  for (const Vec2& p : reference)
    source->push_back(pcl::PointXYZ(float(p.x()), float(p.y()), 0.0f));
  goal->reserve(target.size());
  for (const Vec2& q : target)
    goal->push_back(pcl::PointXYZ(float(q.x() - centre.x()), float(q.y() - centre.y()), 0.0f));

  Icp icp;
  icp.setTransformationEstimation(
      pcl::registration::TransformationEstimation2D<pcl::PointXYZ, pcl::PointXYZ>::Ptr(
          new pcl::registration::TransformationEstimation2D<pcl::PointXYZ, pcl::PointXYZ>));
  icp.setMaxCorrespondenceDistance(params.max_correspondence_m);
  icp.setMaximumIterations(params.max_iterations);
  // The same stopping rule as ours: a step below translation_epsilon_m and rotation_epsilon_rad
  // (PCL compares the squared translation and the cosine of the rotation angle).
  icp.setTransformationEpsilon(params.translation_epsilon_m * params.translation_epsilon_m);
  icp.setTransformationRotationEpsilon(std::cos(params.rotation_epsilon_rad));
  icp.getConvergeCriteria()->setRelativeMSE(1e-12);  // not PCL's default 1e-5 MSE-change rule
  icp.setEuclideanFitnessEpsilon(1e-12);
  auto median = pcl::registration::CorrespondenceRejectorMedianDistance::Ptr(
      new pcl::registration::CorrespondenceRejectorMedianDistance);
  median->setMedianFactor(params.median_factor);
  icp.addCorrespondenceRejector(median);
  if (params.one_to_one) {
    icp.addCorrespondenceRejector(pcl::registration::CorrespondenceRejectorOneToOne::Ptr(
        new pcl::registration::CorrespondenceRejectorOneToOne));
  }
  if (params.ransac) {
    auto ransac = pcl::registration::CorrespondenceRejectorSampleConsensus<pcl::PointXYZ>::Ptr(
        new pcl::registration::CorrespondenceRejectorSampleConsensus<pcl::PointXYZ>);
    ransac->setInlierThreshold(params.ransac_threshold_m);
    ransac->setMaximumIterations(params.ransac_iterations);
    ransac->setRefineModel(false);
    icp.addCorrespondenceRejector(ransac);
  }
  icp.setInputSource(source);
  icp.setInputTarget(goal);
  Eigen::Matrix4f init = Eigen::Matrix4f::Identity();
  const float c = float(std::cos(guess.z())), s = float(std::sin(guess.z()));
  init(0, 0) = c;
  init(0, 1) = -s;
  init(1, 0) = s;
  init(1, 1) = c;
  Cloud aligned;
  icp.align(aligned, init);
  const Eigen::Matrix4f T = icp.getFinalTransformation();
  res.pose = Pose2(double(T(0, 3)) + centre.x(), double(T(1, 3)) + centre.y(),
                   std::atan2(double(T(1, 0)), double(T(0, 0))));
  res.iterations = icp.iterations();
  res.eps_m2 = icp.getFitnessScore(params.max_correspondence_m);
  res.correspondences = int(icp.pairs());
  res.inlier_share = double(res.correspondences) / double(reference.size());
  res.status = icp.hasConverged() ? IcpStatus::kOk : IcpStatus::kNotConverged;
  return res;
}

}  // namespace dronument
