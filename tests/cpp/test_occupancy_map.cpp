// SPDX-License-Identifier: BSD-3-Clause
#include <filesystem>

#include <gtest/gtest.h>

#include <random>

#include "dronument/map/occupancy_map.hpp"
#include "dronument/map/survey_integration.hpp"
#include "test_data.hpp"

using namespace dronument;

TEST(OccupancyMap, RealBuildingFacts) {
  const std::string geb = dronument::testing::geb079_path();
  if (geb.empty())
    GTEST_SKIP() << "geb079.bt not found (set DRONUMENT_DATA or install liboctomap-dev)";
  const OccupancyMap map = OccupancyMap::load(geb);
  EXPECT_NEAR(map.resolution_m(), 0.08, 1e-9);
  EXPECT_EQ(map.num_occupied_leaves(), 143729u);
  const Aabb b = map.bounds();
  EXPECT_NEAR(b.min.x(), -8.0, 0.5);
  EXPECT_NEAR(b.max.x(), 31.0, 1.0);
  EXPECT_NEAR(b.min.y(), -7.5, 0.5);
  EXPECT_NEAR(b.max.y(), 7.5, 0.5);
  EXPECT_NEAR(b.min.z(), -0.3, 0.2);
  EXPECT_NEAR(b.max.z(), 2.8, 0.3);
}

TEST(OccupancyMap, OccupancyQueriesSeeInsertedStates) {
  OccupancyMap map(0.1);
  Points occupied(2, 3), free(1, 3), unknown(1, 3);
  occupied << 1.05, 1.05, 1.05, -2.0, 0.5, 0.3;
  free << 0.55, 0.55, 0.55;
  unknown << 5.0, 5.0, 5.0;
  map.insert_occupied(occupied);
  map.insert_free(free);
  EXPECT_EQ(map.occupancy(occupied)[0], 1);
  EXPECT_EQ(map.occupancy(occupied)[1], 1);
  EXPECT_EQ(map.occupancy(free)[0], 0);
  EXPECT_EQ(map.occupancy(unknown)[0], -1);
  EXPECT_EQ(map.num_occupied_leaves(), 2u);
  EXPECT_EQ(map.occupied_voxel_centers().rows(), 2);
}

TEST(OccupancyMap, InsertScanClearsFreeSpaceAlongRays) {
  OccupancyMap map(0.1);
  Points end(1, 3);
  end << 3.05, 0.05, 0.05;
  map.insert_scan(Vec3(0.05, 0.05, 0.05), end, 10.0);
  Points mid(1, 3);
  mid << 1.55, 0.05, 0.05;
  EXPECT_EQ(map.occupancy(mid)[0], 0);
  EXPECT_EQ(map.occupancy(end)[0], 1);
}

TEST(OccupancyMap, RejectsNonFiniteAndOutOfRangeInput) {
  OccupancyMap map(0.1);
  Points bad(1, 3);
  bad << 0.0, NAN, 0.0;
  EXPECT_THROW(map.insert_occupied(bad), std::invalid_argument);
  EXPECT_THROW(map.occupancy(bad), std::invalid_argument);
  bad << 1e7, 0.0, 0.0;
  EXPECT_THROW(map.insert_occupied(bad), std::invalid_argument);
  EXPECT_THROW(OccupancyMap(-0.1), std::invalid_argument);
  EXPECT_THROW(OccupancyMap(0.0), std::invalid_argument);
}

TEST(OccupancyMap, EmptyMapHasNoGrid) {
  OccupancyMap map(0.1);
  Points o(1, 3), d(1, 3);
  o << 0, 0, 0;
  d << 1, 0, 0;
  EXPECT_THROW(map.cast_rays(o, d, 5.0), std::invalid_argument);
}

TEST(OccupancyMap, FromGridRebuildsTheSameTree) {
  const std::string geb = dronument::testing::geb079_path();
  if (geb.empty())
    GTEST_SKIP() << "geb079.bt not found (set DRONUMENT_DATA or install liboctomap-dev)";
  const OccupancyMap map = OccupancyMap::load(geb);
  const OccupancyMap rebuilt = OccupancyMap::from_grid(map.grid());
  EXPECT_EQ(rebuilt.num_occupied_leaves(), map.num_occupied_leaves());
  EXPECT_EQ(rebuilt.num_leaves(), map.num_leaves());
  const Aabb a = map.bounds(), b = rebuilt.bounds();
  EXPECT_LT((a.min - b.min).norm(), 1e-6);
  EXPECT_LT((a.max - b.max).norm(), 1e-6);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Points probes(20000, 3);
  for (int i = 0; i < probes.rows(); ++i) {
    for (int k = 0; k < 3; ++k) probes(i, k) = a.min[k] + u(rng) * (a.max[k] - a.min[k]);
  }
  EXPECT_EQ(map.occupancy(probes), rebuilt.occupancy(probes));
}

TEST(OccupancyMap, SurveyIntegrationCarvesFreeSpaceAndLeavesShadowsUnknown) {
  // One station at the origin sees a wall at x = 3; a pillar face at x = 1.5, |y| <= 0.3,
  // hides the part of the wall with |y| < 0.6 (those points are not in the survey).
  std::vector<Vec3> pts;
  for (double y = -1.5; y <= 1.5; y += 0.05)
    for (double z = -0.5; z <= 0.5; z += 0.05)
      if (std::abs(y) > 0.6) pts.emplace_back(3.0, y, z);
  for (double y = -0.3; y <= 0.3; y += 0.05)
    for (double z = -0.5; z <= 0.5; z += 0.05) pts.emplace_back(1.5, y, z);
  Points p(pts.size(), 3);
  for (size_t i = 0; i < pts.size(); ++i) p.row(i) = pts[i].transpose();
  IndexVector station = IndexVector::Zero(p.rows());
  Points origin(1, 3);
  origin << 0.0, 0.0, 0.0;
  const OccupancyMap map = integrate_survey(p, station, origin, 0.1, 30.0);
  Points q(4, 3);
  q << 3.05, 1.0, 0.0,  // wall: occupied
      1.0, 0.5, 0.0,    // on a beam: free
      2.2, 0.0, 0.0,    // behind the pillar: never seen
      5.0, 0.0, 0.0;    // beyond the wall: unknown
  const OccupancyVector s = map.occupancy(q);
  EXPECT_EQ(s[0], 1);
  EXPECT_EQ(s[1], 0);
  EXPECT_EQ(s[2], -1);
  EXPECT_EQ(s[3], -1);
  IndexVector bad = IndexVector::Constant(p.rows(), 3);
  EXPECT_THROW(integrate_survey(p, bad, origin, 0.1, 30.0), std::invalid_argument);
}
