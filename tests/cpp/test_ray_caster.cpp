// SPDX-License-Identifier: BSD-3-Clause
// The fast ray caster against OctoMap's castRay on the same octree.
#include <array>
#include <cmath>
#include <cstdlib>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "dronument/core/empty_boxes.hpp"
#include "dronument/map/occupancy_map.hpp"
#include "dronument/map/voxel_grid.hpp"
#include "dronument/world/church.hpp"
#include "test_data.hpp"

using namespace dronument;

namespace {

struct Agreement {
  int rays = 0, both_hit = 0, hit_mismatch = 0, far_apart = 0;
};

// Random rays from free points inside `box`; compares hit or miss and hit positions.
Agreement compare(const OccupancyMap& map, const Aabb& box, int n, double max_range,
                  uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  Points origins(n, 3), dirs(n, 3);
  int k = 0;
  while (k < n) {
    const Vec3 p = box.min + (box.size().array() * Vec3(u(rng), u(rng), u(rng)).array()).matrix();
    Points q(1, 3);
    q.row(0) = p.transpose();
    if (map.occupancy(q)[0] == 1) continue;
    origins.row(k) = p.transpose();
    dirs.row(k) = Vec3(g(rng), g(rng), g(rng)).normalized().transpose();
    ++k;
  }
  const RayHits ref = map.cast_rays_octomap(origins, dirs, max_range);
  const RayHits fast = map.cast_rays(origins, dirs, max_range);
  Agreement a;
  a.rays = n;
  const double tolerance = std::sqrt(3.0) * map.resolution_m();
  for (int i = 0; i < n; ++i) {
    const bool hr = std::isfinite(ref.range_m[i]), hf = std::isfinite(fast.range_m[i]);
    if (hr != hf) {
      ++a.hit_mismatch;
      continue;
    }
    if (!hr) continue;
    ++a.both_hit;
    if ((ref.hit_map.row(i) - fast.hit_map.row(i)).norm() > tolerance) ++a.far_apart;
  }
  return a;
}

}  // namespace

TEST(RayCaster, AgreesWithCastRayInTheChurch) {
  const OccupancyMap map = make_church({}).voxelize(0.10);
  Aabb inside{Vec3(0.5, -8.5, 0.3), Vec3(29.5, 8.5, 14.0)};
  const Agreement a = compare(map, inside, 20000, 40.0, 1);
  EXPECT_GT(a.both_hit, 15000);
  // Hit or miss may differ only at the range limit (castRay measures to voxel centers).
  EXPECT_LE(a.hit_mismatch, a.rays / 1000);
  EXPECT_EQ(a.far_apart, 0) << "hits farther than one voxel from castRay's";
}

TEST(RayCaster, AgreesWithCastRayInRealBuilding) {
  const std::string geb = dronument::testing::geb079_path();
  if (geb.empty())
    GTEST_SKIP() << "geb079.bt not found (set DRONUMENT_DATA or install liboctomap-dev)";
  const OccupancyMap map = OccupancyMap::load(geb);
  Aabb inside{Vec3(-7.0, -6.5, 0.2), Vec3(30.0, 6.5, 2.5)};
  const Agreement a = compare(map, inside, 20000, 30.0, 2);
  EXPECT_GT(a.both_hit, 10000);
  EXPECT_LE(a.hit_mismatch, a.rays / 1000);
  EXPECT_LE(a.far_apart, a.rays / 1000);
}

TEST(RayCaster, RespectsMaxRangeAndReportsEntryDistance) {
  OccupancyMap map(0.1);
  Points wall(1, 3);
  wall << 2.05, 0.05, 0.05;  // voxel [2.0, 2.1) x [0, 0.1) x [0, 0.1)
  map.insert_occupied(wall);
  Points o(1, 3), d(1, 3);
  o << 0.05, 0.05, 0.05;
  d << 1, 0, 0;
  EXPECT_NEAR(map.cast_rays(o, d, 5.0).range_m[0], 1.95, 1e-9);
  EXPECT_TRUE(std::isinf(map.cast_rays(o, d, 1.5).range_m[0]));
  d << -1, 0, 0;
  EXPECT_TRUE(std::isinf(map.cast_rays(o, d, 5.0).range_m[0]));
}

TEST(RayCaster, RejectsBadRays) {
  OccupancyMap map(0.1);
  Points p(1, 3);
  p << 1, 1, 1;
  map.insert_occupied(p);
  Points o(1, 3), d(2, 3);
  o << 0, 0, 0;
  d << 1, 0, 0, 0, 0, 0;
  EXPECT_THROW(map.cast_rays(o, d, 5.0), std::invalid_argument);  // zero direction
  d << 1, 0, 0, NAN, 0, 0;
  EXPECT_THROW(map.cast_rays(o, d, 5.0), std::invalid_argument);
  d << 1, 0, 0, 0, 1, 0;
  EXPECT_THROW(map.cast_rays(o, d, 0.0), std::invalid_argument);
  EXPECT_THROW(map.cast_rays(o, d, -1.0), std::invalid_argument);
  Points o3(3, 3);
  o3.setZero();
  EXPECT_THROW(map.cast_rays(o3, d, 5.0), std::invalid_argument);  // 3 origins, 2 directions
}

TEST(RayCaster, AxisAlignedAndGrazingRaysTerminateAndAgree) {
  // A floor and a wall; rays along voxel and brick boundaries, parallel to the floor.
  OccupancyMap map(0.1);
  std::vector<Vec3> cells;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j) cells.emplace_back(0.05 + 0.1 * i, 0.05 + 0.1 * j, 0.05);
  for (int j = 0; j < 60; ++j)
    for (int k = 0; k < 30; ++k) cells.emplace_back(5.55, 0.05 + 0.1 * j, 0.05 + 0.1 * k);
  map.insert_occupied(
      Eigen::Map<const Points>(cells.data()->data(), Eigen::Index(cells.size()), 3));
  Points o(6, 3), d(6, 3);
  o << 0.4, 0.4, 0.4, 0.8, 1.2, 1.6, 0.4, 0.4, 0.15, 1.0, 1.0, 2.0, 0.5, 0.5, 0.5, 0.8, 0.8, 0.8;
  d << 1, 0, 0, 1, 1e-13, 0, 1, 0, 1e-15, 1, 1, 0, 1, 0, -1e-12, 0, 1, 0;
  const RayHits fast = map.cast_rays(o, d, 20.0);
  const RayHits ref = map.cast_rays_octomap(o, d, 20.0);
  for (int i = 0; i < 6; ++i) {
    ASSERT_EQ(std::isfinite(fast.range_m[i]), std::isfinite(ref.range_m[i])) << i;
    if (std::isfinite(ref.range_m[i])) {
      EXPECT_LE((fast.hit_map.row(i) - ref.hit_map.row(i)).norm(), std::sqrt(3.0) * 0.1) << i;
    }
  }
  EXPECT_NEAR(fast.range_m[0], 5.1, 1e-9);  // wall face at x = 5.5
}

namespace {
// The boxes as defined: the cube grown from radius 0, then the faces round robin.
std::vector<EmptyBox> reference_boxes(const std::vector<uint8_t>& occupied, const Vec3i& n) {
  const BoxSums sums(occupied, n);
  std::vector<EmptyBox> boxes(occupied.size());
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y)
      for (int x = 0; x < n.x(); ++x) {
        const size_t index = (size_t(z) * n.y() + y) * n.x() + x;
        if (occupied[index]) continue;
        const Vec3i c(x, y, z);
        int r = 0;
        while (r < 255 && sums.empty(c.array() - (r + 1), c.array() + (r + 1))) ++r;
        Vec3i lo = c.array() - r, hi = c.array() + r;
        std::array<bool, 6> open{true, true, true, true, true, true};
        for (bool grew = true; grew;) {
          grew = false;
          for (int f = 0; f < 6; ++f) {
            if (!open[f]) continue;
            const int axis = f / 2;
            Vec3i slab_lo = lo, slab_hi = hi;
            if (f % 2 == 0)
              slab_lo[axis] = slab_hi[axis] = lo[axis] - 1;
            else
              slab_lo[axis] = slab_hi[axis] = hi[axis] + 1;
            const int reach = f % 2 == 0 ? c[axis] - slab_lo[axis] : slab_hi[axis] - c[axis];
            if (reach > 255 || !sums.empty(slab_lo, slab_hi)) {
              open[f] = false;
              continue;
            }
            lo = slab_lo.cwiseMin(lo);
            hi = slab_hi.cwiseMax(hi);
            grew = true;
          }
        }
        for (int a = 0; a < 3; ++a) {
          boxes[index].reach[2 * a] = uint8_t(c[a] - lo[a]);
          boxes[index].reach[2 * a + 1] = uint8_t(hi[a] - c[a]);
        }
        boxes[index].leap = (hi - lo).maxCoeff() > 0;
      }
  return boxes;
}
}  // namespace

TEST(EmptyBoxes, SameAsGrowingEveryCubeFromRadiusZero) {
  std::mt19937 rng(5);
  for (const double share : {0.0, 0.002, 0.02, 0.2}) {
    const Vec3i n(37, 23, 19);
    std::vector<uint8_t> occupied(size_t(n.prod()));
    std::bernoulli_distribution hit(share);
    for (auto& o : occupied) o = hit(rng);
    const auto fast = empty_boxes(occupied, n), slow = reference_boxes(occupied, n);
    ASSERT_EQ(fast.size(), slow.size());
    for (size_t i = 0; i < fast.size(); ++i) {
      ASSERT_EQ(fast[i].reach, slow[i].reach) << "cell " << i << " at occupied share " << share;
      ASSERT_EQ(fast[i].leap, slow[i].leap);
    }
  }
}

TEST(VoxelGrid, ALargerGridThanTheLimitIsRefusedBeforeAllocation) {
  EXPECT_EQ(max_grid_voxels(), kDefaultMaxGridVoxels);
  OccupancyMap map(0.1);
  Points two(2, 3);
  two << 0.0, 0.0, 0.0, 200.0, 200.0, 10.0;  // 2000 x 2000 x 100 voxels: 4e8
  map.insert_occupied(two);
  try {
    map.ray_caster();
    FAIL() << "a grid of 4e8 voxels was built";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("DRONUMENT_MAX_GRID_VOXELS"), std::string::npos)
        << error.what();
  }
  setenv("DRONUMENT_MAX_GRID_VOXELS", "1000", 1);
  OccupancyMap small(0.1);
  Points box(2, 3);
  box << 0.0, 0.0, 0.0, 2.0, 2.0, 2.0;  // 21^3 voxels
  small.insert_occupied(box);
  EXPECT_THROW(small.ray_caster(), std::invalid_argument);
  setenv("DRONUMENT_MAX_GRID_VOXELS", "ten", 1);
  EXPECT_THROW(max_grid_voxels(), std::invalid_argument);
  unsetenv("DRONUMENT_MAX_GRID_VOXELS");
  EXPECT_NO_THROW(small.ray_caster());
}

TEST(OccupancyMap, CastRayStopsAtTheKnownSpaceWhateverRangeIsAsked) {
  OccupancyMap map(0.1);
  Points wall(1, 3);
  wall << 3.0, 0.0, 1.0;
  map.insert_occupied(wall);
  Points origin(1, 3), dirs(2, 3);
  origin << 0.0, 0.0, 1.0;
  dirs << 1.0, 0.0, 0.0, 0.0, 1.0, 0.3;  // onto the voxel, and away into unknown space
  const RayHits hits = map.cast_rays_octomap(origin, dirs, 1e18);
  EXPECT_NEAR(hits.range_m[0], 3.0, 0.1);
  EXPECT_TRUE(std::isinf(hits.range_m[1]));
}
