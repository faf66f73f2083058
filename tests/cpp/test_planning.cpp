// SPDX-License-Identifier: BSD-3-Clause
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "dronument/planning/grid_planner.hpp"
#include "dronument/planning/seen_space.hpp"

namespace dronument {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();

// A 4 x 1 x 1 m space of 0.1 m voxels; rays along +x at y = z = 0.55 (voxel row j = k = 5).
SeenSpace corridor() {
  return SeenSpace(Vec3::Zero(), 40, 10, 10, 0.1, 5.0, 1.5, 0.0);
}

void shoot(SeenSpace& s, double t_s, double x0, const std::vector<double>& ranges,
           const std::vector<uint8_t>& supported) {
  Points d(Eigen::Index(ranges.size()), 3);
  VecX r(Eigen::Index(ranges.size()));
  for (size_t i = 0; i < ranges.size(); ++i) {
    d.row(Eigen::Index(i)) << 2.0, 0.0, 0.0;  // any length: normalized inside
    r[Eigen::Index(i)] = ranges[i];
  }
  s.integrate(t_s, Vec3(x0, 0.55, 0.55), d, r, supported);
}

SeenState at_x(const SeenSpace& s, int i) {
  return s.state(Vec3i(i, 5, 5));
}

TEST(SeenSpace, ARayFreesItsVoxelsAndItsReturnIsOccupied) {
  SeenSpace s = corridor();
  shoot(s, 0.5, 0.05, {2.0}, {1});  // the return at x = 2.05: voxel 20
  for (int i = 0; i < 20; ++i) EXPECT_EQ(at_x(s, i), SeenState::kFree) << i;
  EXPECT_EQ(at_x(s, 20), SeenState::kOccupied);
  EXPECT_EQ(at_x(s, 21), SeenState::kUnknown);
  EXPECT_EQ(s.free_count(), 20);
  EXPECT_EQ(s.occupied_count(), 1);
  Points q(3, 3);
  q << 1.0, 0.55, 0.55, 3.0, 0.55, 0.55, -1.0, 0.0, 0.0;
  const VecX first = s.first_free_s(q);
  EXPECT_EQ(first[0], 0.5);
  EXPECT_TRUE(std::isinf(first[1]));
  EXPECT_TRUE(std::isinf(first[2]));  // outside the grid
  const Points occupied = s.occupied_centres();
  ASSERT_EQ(occupied.rows(), 1);
  EXPECT_LT((occupied.row(0) - Eigen::RowVector3d(2.05, 0.55, 0.55)).norm(), 1e-9);
}

TEST(SeenSpace, NothingNearerThanTheMinimumRangeIsSeen) {
  SeenSpace s(Vec3::Zero(), 40, 10, 10, 0.1, 5.0, 1.5, 0.2);
  shoot(s, 0.0, 0.05, {2.0}, {1});
  // From x = 0.05: voxels 0-2 are entered nearer than 0.2 m (the camera's own voxel too).
  for (int i = 0; i < 3; ++i) EXPECT_EQ(at_x(s, i), SeenState::kUnknown) << i;
  for (int i = 3; i < 20; ++i) EXPECT_EQ(at_x(s, i), SeenState::kFree) << i;
  EXPECT_THROW(SeenSpace(Vec3::Zero(), 4, 4, 4, 0.1, 5.0, 1.5, 6.0), std::invalid_argument);
}

TEST(SeenSpace, RaysLeftOutOfTheFreeWalkStillHit) {
  SeenSpace s = corridor();
  Points d(1, 3);
  d << 1.0, 0.0, 0.0;
  s.integrate(0.0, Vec3(0.05, 0.55, 0.55), d, VecX::Constant(1, 2.0), {1}, {0});
  EXPECT_EQ(at_x(s, 20), SeenState::kOccupied);
  EXPECT_EQ(s.free_count(), 0);
  EXPECT_THROW(s.integrate(1.0, Vec3(0.05, 0.55, 0.55), d, VecX::Constant(1, 2.0), {1}, {0, 1}),
               std::invalid_argument);
}

TEST(SeenSpace, AnUnsupportedReturnFreesUpToItAndIsNotAHit) {
  SeenSpace s = corridor();
  shoot(s, 0.0, 0.05, {2.0, kNaN}, {0, 0});
  EXPECT_EQ(s.occupied_count(), 0);
  // The NaN ray frees 5 m (clipped to the 4 m grid): every voxel of the row.
  for (int i = 0; i < 40; ++i) EXPECT_EQ(at_x(s, i), SeenState::kFree) << i;
}

TEST(SeenSpace, FreeNeverOverridesOccupiedExceptNearWithoutAHit) {
  SeenSpace s = corridor();
  shoot(s, 0.0, 0.05, {2.0}, {1});
  ASSERT_EQ(at_x(s, 20), SeenState::kOccupied);
  // A ray through it 1.9 m from the camera (beyond the 1.5 m clearing range): kept.
  shoot(s, 1.0, 0.05, {kNaN}, {0});
  EXPECT_EQ(at_x(s, 20), SeenState::kOccupied);
  // Near (entered 0.95 m from the camera) but another ray of the frame hits it: kept.
  shoot(s, 2.0, 1.05, {kNaN, 1.0}, {0, 1});
  EXPECT_EQ(at_x(s, 20), SeenState::kOccupied);
  // Near without a hit: the person left, the voxel clears; first seen free now.
  shoot(s, 3.0, 1.05, {kNaN}, {0});
  EXPECT_EQ(at_x(s, 20), SeenState::kFree);
  EXPECT_EQ(s.occupied_count(), 0);
  Points q(1, 3);
  q << 2.05, 0.55, 0.55;
  EXPECT_EQ(s.first_free_s(q)[0], 3.0);
}

// A person seen at x = 2.05 walks on out of view: with a 10 s memory the voxel is unknown
// again once no frame has hit it for 10 s (not free: nothing unseen is flown into), and a ray
// then frees it. A surface hit again within the memory stays.
TEST(SeenSpace, AnObstacleNoFrameHitsForTheMemoryBecomesUnknown) {
  SeenSpace s(Vec3::Zero(), 40, 10, 10, 0.1, 5.0, 0.0, 0.0, 10.0);
  shoot(s, 0.0, 0.05, {2.0}, {1});
  ASSERT_EQ(at_x(s, 20), SeenState::kOccupied);
  shoot(s, 9.0, 0.05, {1.0}, {1});  // something nearer hides it; the memory has not run out
  EXPECT_EQ(at_x(s, 20), SeenState::kOccupied);
  EXPECT_EQ(at_x(s, 10), SeenState::kOccupied);
  shoot(s, 10.5, 0.05, {0.5}, {1});  // 10.5 s after its last hit: forgotten
  EXPECT_EQ(at_x(s, 20), SeenState::kUnknown);
  EXPECT_EQ(at_x(s, 10), SeenState::kOccupied);  // hit 1.5 s ago
  EXPECT_EQ(s.occupied_count(), 2);              // voxels 10 and 5
  shoot(s, 12.0, 0.05, {3.0}, {1});              // the way is clear: its ray frees what it crosses
  EXPECT_EQ(at_x(s, 20), SeenState::kFree);
  EXPECT_EQ(at_x(s, 10), SeenState::kOccupied);  // free never overrides a remembered hit
  shoot(s, 20.0, 0.05, {3.0}, {1});
  EXPECT_EQ(at_x(s, 10), SeenState::kFree);  // forgotten at 19.0, then crossed
  EXPECT_THROW(SeenSpace(Vec3::Zero(), 4, 4, 4, 0.1, 5.0, 1.5, 0.2, 0.0), std::invalid_argument);
}

TEST(SeenSpace, RefusesTimeGoingBackwardsAndMismatchedRays) {
  SeenSpace s = corridor();
  shoot(s, 2.0, 0.05, {1.0}, {1});
  EXPECT_THROW(shoot(s, 1.0, 0.05, {1.0}, {1}), std::invalid_argument);
  try {
    shoot(s, 1.0, 0.05, {1.0}, {1});
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("t_s"), std::string::npos);
  }
  EXPECT_THROW(shoot(s, 3.0, 0.05, {1.0, 2.0}, {1}), std::invalid_argument);
  Points zero = Points::Zero(1, 3);
  EXPECT_THROW(s.integrate(3.0, Vec3(0.05, 0.55, 0.55), zero, VecX::Ones(1), {1}),
               std::invalid_argument);
  EXPECT_THROW(SeenSpace(Vec3::Zero(), 0, 1, 1, 0.1), std::invalid_argument);
  EXPECT_THROW(SeenSpace(Vec3::Zero(), 1000, 1000, 100, 0.1), std::invalid_argument);
  EXPECT_THROW(SeenSpace(Vec3::Zero(), 1, 1, 1, -0.1), std::invalid_argument);
}

TEST(SeenSpace, MarkFreeFreesTheVoxelsWithinTheRadius) {
  SeenSpace s = corridor();
  Points c(1, 3);
  c << 1.0, 0.5, 0.5;
  s.mark_free(c, 0.1, 0.0);  // the 8 voxels around the corner point (centres 0.087 m away)
  EXPECT_EQ(s.free_count(), 8);
  EXPECT_TRUE(s.seen_free(c, 0.05)[0]);
  EXPECT_FALSE(s.seen_free(c, 0.2)[0]);
  // A point 3 cm inside a free voxel's face: a 4 cm sphere reaches into the unseen neighbour
  // (whose centre is 8 cm away); a 2 cm one stays in free voxels.
  Points near_face(1, 3);
  near_face << 1.05, 0.43, 0.5;
  EXPECT_FALSE(s.seen_free(near_face, 0.04)[0]);
  EXPECT_TRUE(s.seen_free(near_face, 0.02)[0]);
  Points outside(1, 3);
  outside << -1.0, 0.5, 0.5;
  EXPECT_FALSE(s.seen_free(outside, 0.0)[0]);
}

TEST(SeenSpace, ObstacleDistanceIsToTheNearestOccupiedCentre) {
  SeenSpace s = corridor();
  shoot(s, 0.0, 0.05, {2.0}, {1});
  Points q(2, 3);
  q << 1.05, 0.55, 0.55, 2.05, 0.85, 0.55;
  const VecX d = s.obstacle_distance(q, 2.0);
  EXPECT_NEAR(d[0], 1.0, 1e-9);
  EXPECT_NEAR(d[1], 0.3, 1e-9);
  EXPECT_TRUE(std::isinf(s.obstacle_distance(q, 0.5)[0]));
}

// ---- The grid planner ----

struct Box {
  int nx, ny, nz;
  double res = 0.1;
  Vec3 lo = Vec3::Zero();
  std::vector<uint8_t> cells;
  Box(int x, int y, int z) : nx(x), ny(y), nz(z), cells(size_t(x) * y * z, 1) {}
  void block(int x, int y, int z) { cells[(size_t(z) * ny + y) * nx + x] = 0; }
  Points plan(const Vec3& a, const Vec3& b, const GridPathParams& p = {}) const {
    return plan_path(cells.data(), nx, ny, nz, lo, res, a, b, p);
  }
  bool straight(const Vec3& a, const Vec3& b) const {
    return segment_traversable(cells.data(), nx, ny, nz, lo, res, a, b, -1.0);
  }
};

// Every leg of `path` traversable.
void expect_traversable(const Box& box, const Points& path) {
  for (Eigen::Index k = 0; k + 1 < path.rows(); ++k)
    EXPECT_TRUE(box.straight(path.row(k).transpose(), path.row(k + 1).transpose())) << k;
}

TEST(GridPlanner, AStraightCorridorIsOneSegment) {
  const Box box(40, 5, 5);
  const Vec3 a(0.25, 0.25, 0.25), b(3.75, 0.25, 0.25);
  const Points path = box.plan(a, b);
  ASSERT_EQ(path.rows(), 2);
  EXPECT_EQ((path.row(0).transpose() - a).norm(), 0.0);
  EXPECT_EQ((path.row(1).transpose() - b).norm(), 0.0);
}

TEST(GridPlanner, AWallIsPassedThroughItsGap) {
  Box box(40, 40, 3);
  for (int y = 0; y < 40; ++y)
    for (int z = 0; z < 3; ++z)
      if (y < 30 || y > 33) box.block(20, y, z);
  const Vec3 a(0.55, 0.55, 0.15), b(3.55, 0.55, 0.15);
  const Points path = box.plan(a, b);
  ASSERT_GE(path.rows(), 3);
  expect_traversable(box, path);
  double max_y = 0.0;
  for (Eigen::Index k = 0; k < path.rows(); ++k) max_y = std::max(max_y, path(k, 1));
  EXPECT_GE(max_y, 3.0);
  EXPECT_LE(max_y, 3.4);
}

TEST(GridPlanner, ClimbsWithinTheElevationLimit) {
  const Box box(160, 20, 60);
  const Vec3 a(0.55, 1.05, 0.25), b(3.05, 1.05, 5.25);  // 5 m up, 2.5 m across
  const GridPathParams params;
  const Points path = box.plan(a, b, params);
  ASSERT_GE(path.rows(), 2);
  EXPECT_LT((path.row(path.rows() - 1).transpose() - b).norm(), 1e-12);
  expect_traversable(box, path);
  double horizontal = 0.0;
  for (Eigen::Index k = 0; k + 1 < path.rows(); ++k) {
    const Eigen::RowVector3d d = path.row(k + 1) - path.row(k);
    const double h = d.head<2>().norm();
    horizontal += h;
    EXPECT_LE(std::atan2(std::abs(d.z()), h), params.max_elevation_rad + 1e-9) << k;
  }
  EXPECT_GE(horizontal, 5.0 / std::tan(params.max_elevation_rad) - 1e-6);
}

TEST(GridPlanner, BlockedPointsForceADetour) {
  const Box box(40, 20, 1);
  const Vec3 a(0.25, 1.05, 0.05), b(3.75, 1.05, 0.05), obstacle(2.0, 1.05, 0.05);
  EXPECT_EQ(box.plan(a, b).rows(), 2);
  GridPathParams params;
  params.blocked = obstacle.transpose();
  params.blocked_radius_m = 0.5;
  const Points path = box.plan(a, b, params);
  ASSERT_GE(path.rows(), 3);
  // Every leg keeps the blocked cells' distance (0.5 m less half a cell's diagonal).
  for (Eigen::Index k = 0; k + 1 < path.rows(); ++k) {
    const Vec3 p = path.row(k).transpose(), q = path.row(k + 1).transpose();
    for (double s = 0.0; s <= 1.0; s += 0.01)
      EXPECT_GT((p + s * (q - p) - obstacle).norm(), 0.5 - 0.08) << k;
  }
}

TEST(GridPlanner, AnEnclosedGoalHasNoPath) {
  Box box(20, 20, 20);
  for (int x = 8; x <= 12; ++x)
    for (int y = 8; y <= 12; ++y)
      for (int z = 8; z <= 12; ++z)
        if (x == 8 || x == 12 || y == 8 || y == 12 || z == 8 || z == 12) box.block(x, y, z);
  const Points path = box.plan(Vec3(0.15, 0.15, 0.15), Vec3(1.05, 1.05, 1.05));
  EXPECT_EQ(path.rows(), 0);
  EXPECT_EQ(path.cols(), 3);
}

TEST(GridPlanner, AGoalThatBlockedPointsCloseHasNoPathNotAnError) {
  // A person standing on the goal: no way now (the caller waits), while a goal in a wall of
  // the map itself is refused.
  const Box box(40, 20, 1);
  const Vec3 a(0.25, 1.05, 0.05), b(3.75, 1.05, 0.05);
  GridPathParams params;
  params.blocked = b.transpose();
  params.blocked_radius_m = 1.5;  // wider than the snap radius
  const Points on_goal = box.plan(a, b, params);
  EXPECT_EQ(on_goal.rows(), 0);
  EXPECT_EQ(on_goal.cols(), 3);
  params.blocked = a.transpose();
  EXPECT_EQ(box.plan(a, b, params).rows(), 0);  // one next to the vehicle: the same
  Box walled(40, 20, 1);
  for (int x = 20; x < 40; ++x)
    for (int y = 0; y < 20; ++y) walled.block(x, y, 0);
  EXPECT_THROW(walled.plan(a, b, params), std::invalid_argument);
}

TEST(GridPlanner, RunsOutOfExpansionsWithoutAPath) {
  Box box(40, 40, 3);
  for (int y = 0; y < 40; ++y)
    for (int z = 0; z < 3; ++z)
      if (y < 30) box.block(20, y, z);
  GridPathParams few;
  few.max_expansions = 10;
  EXPECT_EQ(box.plan(Vec3(0.55, 0.55, 0.15), Vec3(3.55, 0.55, 0.15), few).rows(), 0);
}

TEST(GridPlanner, ASegmentIsCheckedForCellsAndElevation) {
  const Box box(40, 5, 20);
  const Vec3 a(0.25, 0.25, 0.25);
  const double limit = 25.0 * M_PI / 180.0;
  auto ok = [&](const Vec3& b, double elevation) {
    return segment_traversable(box.cells.data(), box.nx, box.ny, box.nz, box.lo, box.res, a, b,
                               elevation);
  };
  EXPECT_TRUE(ok(Vec3(3.25, 0.25, 1.25), limit));   // 18.4 degrees
  EXPECT_FALSE(ok(Vec3(1.25, 0.25, 1.25), limit));  // 45 degrees
  EXPECT_TRUE(ok(Vec3(1.25, 0.25, 1.25), -1.0));    // the elevation ignored
  EXPECT_FALSE(ok(Vec3(4.25, 0.25, 0.25), limit));  // out of the grid
}

TEST(GridPlanner, SnapsAStartInABlockedCellAndRefusesBadEnds) {
  Box box(20, 20, 3);
  box.block(0, 0, 1);
  const Vec3 start(0.05, 0.05, 0.15), goal(1.55, 0.05, 0.15);
  const Points path = box.plan(start, goal);
  ASSERT_GE(path.rows(), 3);  // the raw start, the cell it snapped to, ...
  EXPECT_EQ((path.row(0).transpose() - start).norm(), 0.0);
  EXPECT_THROW(box.plan(Vec3(-0.5, 0.5, 0.15), goal), std::invalid_argument);
  EXPECT_THROW(box.plan(start, Vec3(0.5, kNaN, 0.15)), std::invalid_argument);
  Box walled(20, 20, 3);
  for (int x = 0; x < 20; ++x)
    for (int y = 0; y < 20; ++y)
      for (int z = 0; z < 3; ++z)
        if (x < 15) walled.block(x, y, z);
  GridPathParams near;
  near.snap_radius_m = 0.3;
  try {
    walled.plan(start, goal, near);
    ADD_FAILURE() << "no throw";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("start"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace dronument
