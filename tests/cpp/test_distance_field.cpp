// SPDX-License-Identifier: BSD-3-Clause
#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "dronument/map/occupancy_map.hpp"

using namespace dronument;

TEST(DistanceField, MatchesBruteForceOnRandomVoxels) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  OccupancyMap map(0.1);
  Points occupied(40, 3);
  for (int i = 0; i < 40; ++i) occupied.row(i) << u(rng), u(rng), 0.5 * u(rng);
  map.insert_occupied(occupied);
  const VoxelGrid& grid = map.grid();
  const DistanceField& field = map.distance_field();
  // Occupied cell centers in the grid.
  std::vector<Vec3> sites;
  for (int k = 0; k < grid.dims().z(); ++k)
    for (int j = 0; j < grid.dims().y(); ++j)
      for (int i = 0; i < grid.dims().x(); ++i)
        if (grid.state({i, j, k}) == CellState::kOccupied)
          sites.push_back(grid.center_of({i, j, k}));
  ASSERT_GE(sites.size(), 30u);
  size_t checked = 0;
  for (int k = 0; k < grid.dims().z(); k += 2)
    for (int j = 0; j < grid.dims().y(); j += 3)
      for (int i = 0; i < grid.dims().x(); i += 3) {
        const Vec3 c = grid.center_of({i, j, k});
        double best = std::numeric_limits<double>::infinity();
        for (const auto& s : sites) best = std::min(best, (s - c).norm());
        EXPECT_NEAR(field.at(grid.index(i, j, k)), best, 1e-4);
        ++checked;
      }
  EXPECT_GT(checked, 300u);
}

TEST(DistanceField, LookupOutsideGridReturnsDefault) {
  OccupancyMap map(0.2);
  Points p(1, 3);
  p << 0.1, 0.1, 0.1;
  map.insert_occupied(p);
  EXPECT_FLOAT_EQ(map.distance_field().lookup(Vec3(0.1, 0.1, 0.1), -1.0f), 0.0f);
  EXPECT_FLOAT_EQ(map.distance_field().lookup(Vec3(50, 0, 0), -1.0f), -1.0f);
}
