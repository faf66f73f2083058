// SPDX-License-Identifier: BSD-3-Clause
#include <filesystem>

#include <gtest/gtest.h>

#include "dronument/map/occupancy_map.hpp"
#include "test_data.hpp"

using namespace dronument;

TEST(OccupancyMap, RealBuildingFacts) {
  const std::string geb = dronument::testing::geb079_path();
  if (geb.empty()) GTEST_SKIP() << "geb079.bt not found (set DRONUMENT_DATA or install liboctomap-dev)";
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
