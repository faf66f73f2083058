// SPDX-License-Identifier: BSD-3-Clause
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "dronument/prep/cloud_filters.hpp"
#include "dronument/prep/ground.hpp"

using namespace dronument;

namespace {

// A 4 x 4 m floor at z = 0 (with range noise) and four 2 m walls, sampled every `step` m.
Points room(double step, double noise, uint32_t seed, double hole_radius = 0.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, noise);
  std::vector<Vec3> pts;
  for (double x = 0; x <= 4.0; x += step)
    for (double y = 0; y <= 4.0; y += step) {
      if (std::hypot(x - 2.0, y - 2.0) < hole_radius) continue;
      pts.emplace_back(x, y, n(rng));
    }
  for (double s = 0; s <= 4.0; s += step)
    for (double z = 0; z <= 2.0; z += step) {
      pts.emplace_back(s, n(rng), z), pts.emplace_back(s, 4.0 + n(rng), z);
      pts.emplace_back(n(rng), s, z), pts.emplace_back(4.0 + n(rng), s, z);
    }
  Points out(Eigen::Index(pts.size()), 3);
  for (size_t i = 0; i < pts.size(); ++i) out.row(Eigen::Index(i)) = pts[i].transpose();
  return out;
}

}  // namespace

TEST(CloudFilters, VoxelAverageKeepsLabelsApart) {
  Points p(4, 3);
  p << 0.01, 0.01, 0.01, 0.03, 0.03, 0.03, 0.02, 0.02, 0.02, 0.5, 0.5, 0.5;
  IndexVector labels(4);
  labels << 0, 0, 1, 0;
  const LabelledPoints out = voxel_average(p, labels, 0.1);
  ASSERT_EQ(out.points.rows(), 3);
  EXPECT_TRUE(out.points.row(0).isApprox(Eigen::RowVector3d(0.02, 0.02, 0.02)));
  EXPECT_EQ(out.labels[0], 0);
  EXPECT_EQ(out.labels[2], 1);
}

TEST(CloudFilters, MedianFilterReducesRangeNoise) {
  const Points p = room(0.02, 0.01, 1);
  const Neighbours nn = nearest_neighbours(p, 9);
  const Points smooth = median_filter(p, nn);
  double before = 0, after = 0;
  int n = 0;
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    if (p(i, 0) < 0.2 || p(i, 0) > 3.8 || p(i, 1) < 0.2 || p(i, 1) > 3.8)
      continue;  // floor interior
    before += p(i, 2) * p(i, 2);
    after += smooth(i, 2) * smooth(i, 2);
    ++n;
  }
  ASSERT_GT(n, 1000);
  EXPECT_LT(std::sqrt(after / n), 0.7 * std::sqrt(before / n));
}

TEST(CloudFilters, StatisticalOutliersAreRemoved) {
  Points p = room(0.05, 0.003, 2);
  const Eigen::Index n = p.rows();
  Points with(n + 20, 3);
  with.topRows(n) = p;
  for (int i = 0; i < 20; ++i)
    with.row(n + i) << 2.0 + 0.3 * i, -3.0 - 0.2 * i, 5.0;  // dust far away
  const MaskVector keep = statistical_inliers(nearest_neighbours(with, 8), 2.0);
  EXPECT_EQ(keep.tail(20).count(), 0);
  EXPECT_GT(double(keep.head(n).count()), 0.97 * n);
}

TEST(CloudFilters, UniformSampleKeepsThePointNearestEachVoxelCentre) {
  Points p(3, 3);
  p << 0.01, 0.01, 0.01, 0.05, 0.04, 0.06, 0.12, 0.0, 0.0;
  const IndexVector kept = uniform_sample(p, 0.1);
  ASSERT_EQ(kept.size(), 2);
  EXPECT_EQ(kept[0], 1);
  EXPECT_EQ(kept[1], 2);
}

TEST(CloudFilters, RejectsBadInput) {
  Points empty(0, 3);
  IndexVector none(0);
  EXPECT_THROW(voxel_average(empty, none, 0.1), std::invalid_argument);
  Points p(2, 3);
  p << 0, 0, 0, 1e9, 0, 0;
  IndexVector two = IndexVector::Zero(2);
  EXPECT_THROW(voxel_average(p, two, 0.01), std::invalid_argument);  // needs a local origin
  EXPECT_THROW(uniform_sample(p, -1.0), std::invalid_argument);
  EXPECT_THROW(nearest_neighbours(p, 8), std::invalid_argument);
}

TEST(Ground, PlaneIsFoundUnderWallsAndNoise) {
  Points p = room(0.05, 0.005, 3);
  // Tilt by 1 degree about y and lift by 0.3 m.
  const double a = M_PI / 180.0;
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    const double x = p(i, 0), z = p(i, 2);
    p(i, 0) = std::cos(a) * x + std::sin(a) * z;
    p(i, 2) = -std::sin(a) * x + std::cos(a) * z + 0.3;
  }
  const GroundFit fit = fit_ground_plane(p);
  EXPECT_NEAR(std::acos(fit.plane.normal.z()), a, 0.002);
  EXPECT_NEAR(fit.plane.z_at(0.0, 2.0), 0.3, 0.01);
  EXPECT_LT(fit.rms_m, 0.01);
}

TEST(Ground, NoFloorIsAnError) {
  std::vector<Vec3> wall;
  for (double y = 0; y < 4; y += 0.05)
    for (double z = 0; z < 2; z += 0.05) wall.emplace_back(0.0, y, z);
  Points p(Eigen::Index(wall.size()), 3);
  for (size_t i = 0; i < wall.size(); ++i) p.row(Eigen::Index(i)) = wall[i].transpose();
  EXPECT_THROW(fit_ground_plane(p), std::invalid_argument);
}

TEST(Ground, FillCoversHolesInsideTheFootprintOnly) {
  const Points p = room(0.05, 0.0, 4, /*hole_radius=*/0.5);
  const Plane floor{Vec3::UnitZ(), 0.0};
  const Points fill = ground_fill(p, floor, 0.1, 0.05);
  // About pi * 0.5^2 / 0.1^2 = 78 cells of the hole, none outside the walls.
  EXPECT_GT(fill.rows(), 60);
  EXPECT_LT(fill.rows(), 110);
  for (Eigen::Index i = 0; i < fill.rows(); ++i) {
    EXPECT_LT(std::hypot(fill(i, 0) - 2.0, fill(i, 1) - 2.0), 0.65);
    EXPECT_NEAR(fill(i, 2), 0.0, 1e-12);
  }
}
