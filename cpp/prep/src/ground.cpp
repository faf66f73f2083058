// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/prep/ground.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <vector>

#include <pcl/console/print.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_perpendicular_plane.h>
#include <Eigen/Eigenvalues>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

// Least-squares plane through points (centroid and smallest principal axis), normal up.
Plane fit_least_squares(const std::vector<Vec3>& pts) {
  Vec3 mean = Vec3::Zero();
  for (const auto& p : pts) mean += p;
  mean /= double(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
  Vec3 n = eig.eigenvectors().col(0);
  if (n.z() < 0) n = -n;
  return {n, n.dot(mean)};
}

}  // namespace

GroundFit fit_ground_plane(const PointsRef& p_map, const GroundFitParams& params) {
  require(p_map.rows() >= 3, "ground plane: the cloud has fewer than three points");
  require_finite(p_map, "points");
  // The lowest level, robust to stray points below the floor.
  std::vector<double> z(size_t(p_map.rows()));
  for (Eigen::Index i = 0; i < p_map.rows(); ++i) z[size_t(i)] = p_map(i, 2);
  const size_t q = std::min(z.size() - 1, size_t(params.lowest_quantile * double(z.size())));
  std::nth_element(z.begin(), z.begin() + q, z.end());
  const double z_low = z[q];
  // Candidates, shifted to their centroid for float precision in PCL.
  std::vector<Vec3> candidates;
  for (Eigen::Index i = 0; i < p_map.rows(); ++i) {
    if (p_map(i, 2) <= z_low + params.band_m) candidates.push_back(p_map.row(i).transpose());
  }
  const size_t min_candidates = 50;
  if (candidates.size() < min_candidates) {
    throw std::invalid_argument(
        "no floor found: only " + std::to_string(candidates.size()) +
        " points lie near the survey's lowest level (a survey needs points on the floor)");
  }
  Vec3 shift = Vec3::Zero();
  for (const auto& c : candidates) shift += c;
  shift /= double(candidates.size());
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->reserve(candidates.size());
  for (const auto& c : candidates) {
    const Vec3 d = c - shift;
    cloud->push_back(pcl::PointXYZ(float(d.x()), float(d.y()), float(d.z())));
  }
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);  // degenerate samples are expected
  // Deterministic sampling (random = false seeds PCL's generator with a constant).
  pcl::SampleConsensusModelPerpendicularPlane<pcl::PointXYZ>::Ptr model(
      new pcl::SampleConsensusModelPerpendicularPlane<pcl::PointXYZ>(cloud, /*random=*/false));
  model->setAxis(Eigen::Vector3f::UnitZ());
  model->setEpsAngle(params.max_tilt_deg * M_PI / 180.0);
  pcl::RandomSampleConsensus<pcl::PointXYZ> ransac(model, params.inlier_m);
  ransac.setMaxIterations(params.iterations);
  const bool ok = ransac.computeModel();
  std::vector<int> inliers;
  if (ok) ransac.getInliers(inliers);
  if (!ok || double(inliers.size()) < params.min_inlier_fraction * double(candidates.size())) {
    throw std::invalid_argument(
        "no floor found: no near-horizontal plane fits the survey's lowest points (" +
        std::to_string(inliers.size()) + " of " + std::to_string(candidates.size()) +
        " candidates); check that the cloud is z-up and includes the floor");
  }
  std::vector<Vec3> inlier_points;
  inlier_points.reserve(inliers.size());
  for (int i : inliers) inlier_points.push_back(candidates[size_t(i)]);
  GroundFit fit;
  fit.plane = fit_least_squares(inlier_points);
  fit.candidates = candidates.size();
  fit.inliers = inliers.size();
  double sq = 0.0;
  for (const auto& p : inlier_points) sq += std::pow(fit.plane.signed_distance(p), 2);
  fit.rms_m = std::sqrt(sq / double(inlier_points.size()));
  return fit;
}

Points ground_fill(const PointsRef& p_map, const Plane& plane, double spacing_m,
                   double tolerance_m) {
  require(p_map.rows() > 0, "ground fill: the cloud is empty");
  require_finite(p_map, "points");
  require_positive(spacing_m, "spacing_m");
  require_positive(tolerance_m, "tolerance_m");
  require(plane.normal.z() > 0.5, "ground fill: the plane is not near-horizontal");
  // Columns of cells one cell beyond the cloud's bounds on every side.
  const Eigen::Vector2d lo =
      p_map.leftCols(2).colwise().minCoeff().transpose().array() - 1.5 * spacing_m;
  const Eigen::Vector2d hi =
      p_map.leftCols(2).colwise().maxCoeff().transpose().array() + 1.5 * spacing_m;
  const int nx = int(std::ceil((hi.x() - lo.x()) / spacing_m)),
            ny = int(std::ceil((hi.y() - lo.y()) / spacing_m));
  require(double(nx) * ny < 4e8,
          "ground fill: the footprint grid is too large; use a larger spacing");
  std::vector<uint8_t> covered(size_t(nx) * ny, 0), floor(size_t(nx) * ny, 0);
  for (Eigen::Index i = 0; i < p_map.rows(); ++i) {
    const int cx = int((p_map(i, 0) - lo.x()) / spacing_m),
              cy = int((p_map(i, 1) - lo.y()) / spacing_m);
    const size_t c = size_t(cy) * nx + cx;
    covered[c] = 1;
    if (std::abs(plane.signed_distance(p_map.row(i).transpose())) <= tolerance_m) floor[c] = 1;
  }
  // Flood the outside from the border through empty columns.
  std::vector<uint8_t> outside(covered.size(), 0);
  std::deque<std::pair<int, int>> queue;
  auto push = [&](int x, int y) {
    if (x < 0 || y < 0 || x >= nx || y >= ny) return;
    const size_t c = size_t(y) * nx + x;
    if (covered[c] || outside[c]) return;
    outside[c] = 1;
    queue.emplace_back(x, y);
  };
  for (int x = 0; x < nx; ++x) push(x, 0), push(x, ny - 1);
  for (int y = 0; y < ny; ++y) push(0, y), push(nx - 1, y);
  while (!queue.empty()) {
    const auto [x, y] = queue.front();
    queue.pop_front();
    push(x + 1, y), push(x - 1, y), push(x, y + 1), push(x, y - 1);
  }
  std::vector<Vec3> fill;
  for (int y = 0; y < ny; ++y)
    for (int x = 0; x < nx; ++x) {
      const size_t c = size_t(y) * nx + x;
      if (outside[c] || floor[c]) continue;
      const double px = lo.x() + (x + 0.5) * spacing_m, py = lo.y() + (y + 0.5) * spacing_m;
      fill.emplace_back(px, py, plane.z_at(px, py));
    }
  Points out(Eigen::Index(fill.size()), 3);
  for (size_t i = 0; i < fill.size(); ++i) out.row(Eigen::Index(i)) = fill[i].transpose();
  return out;
}

}  // namespace dronument
