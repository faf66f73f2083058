// SPDX-License-Identifier: BSD-3-Clause
#include <cmath>

#include <gtest/gtest.h>

#include "test_data.hpp"

#include "dronument/core/random.hpp"
#include "dronument/world/church.hpp"
#include "dronument/world/voxel_world.hpp"
#include "dronument/world/world.hpp"
#include "rooms.hpp"

using namespace dronument;

TEST(World, BoxRoomRangesAreAnalytic) {
  const World room = dronument::testing::box_room();
  const Vec3 o(3.0, 2.0, 1.5);
  for (int i = 0; i < 360; ++i) {
    const double a = i * M_PI / 180.0;
    const Vec3 d(std::cos(a), std::sin(a), 0.0);
    const double tx = d.x() > 1e-12    ? (10.0 - o.x()) / d.x()
                      : d.x() < -1e-12 ? -o.x() / d.x()
                                       : INFINITY;
    const double ty = d.y() > 1e-12    ? (6.0 - o.y()) / d.y()
                      : d.y() < -1e-12 ? -o.y() / d.y()
                                       : INFINITY;
    EXPECT_NEAR(room.cast(o, d, 50.0), std::min(tx, ty), 1e-9) << "beam " << i;
  }
  EXPECT_NEAR(room.cast(o, Vec3::UnitZ(), 50.0), 2.5, 1e-12);
  EXPECT_NEAR(room.cast(o, -Vec3::UnitZ(), 50.0), 1.5, 1e-12);
  EXPECT_TRUE(std::isinf(room.cast(o, Vec3::UnitX(), 5.0)));  // wall beyond max range
}

TEST(World, CurvedSolidsIntersectAnalytically) {
  // Half barrel vault over z >= 2: inner radius 3 around the x axis through (0, 0, 2).
  std::vector<Primitive> p;
  p.push_back(Primitive::make_cylinder_shell({0, 0, 2}, 0, 3.0, 0.5, 0.0, 10.0, "vault")
                  .clipped({Vec3::UnitZ(), 2.0}));
  p.push_back(Primitive::make_cylinder({5, 0, 0}, 2, 0.5, 0.0, 2.0, "pillar"));
  p.push_back(Primitive::make_sphere_shell({20, 0, 0}, 2.0, 0.3, "dome"));
  const World w(p);
  EXPECT_NEAR(w.cast({5, 0, 2.5}, Vec3::UnitZ(), 20.0), 2.5, 1e-9);  // crown at z = 5
  // Diagonal ray: |(0, 0.5) + s (1, 1)| = 3 with s = t / sqrt(2).
  EXPECT_NEAR(w.cast({5, 0, 2.5}, Vec3(0, 1, 1).normalized(), 20.0),
              std::sqrt(2.0) * (-1.0 + std::sqrt(71.0)) / 4.0, 1e-9);
  EXPECT_TRUE(std::isinf(w.cast({8, 0, 1.5}, Vec3::UnitY(), 20.0)));  // below the clip: open
  EXPECT_NEAR(w.cast({2, 0, 1.0}, Vec3::UnitX(), 20.0), 2.5, 1e-9);   // pillar face at x = 4.5
  EXPECT_NEAR(w.cast({20, 0, 0}, Vec3::UnitX(), 20.0), 2.0, 1e-9);    // inside the dome
  EXPECT_NEAR(w.cast({25, 0, 0}, -Vec3::UnitX(), 20.0), 2.7, 1e-9);   // outer surface
  Points q(3, 3);
  q << 5, 0, 5.2, 5, 0, 1.0, 5, 2.0, 1.0;
  const MaskVector inside = w.contains(q);
  EXPECT_TRUE(inside[0]);
  EXPECT_TRUE(inside[1]);
  EXPECT_FALSE(inside[2]);
}

TEST(World, ChurchIsDeterministicForASeed) {
  ChurchParams p;
  p.seed = 3;
  const World a = make_church(p), b = make_church(p);
  ASSERT_EQ(a.primitives().size(), b.primitives().size());
  for (size_t i = 0; i < a.primitives().size(); ++i) {
    EXPECT_EQ(a.primitives()[i].bounds().min, b.primitives()[i].bounds().min);
    EXPECT_EQ(a.primitives()[i].bounds().max, b.primitives()[i].bounds().max);
  }
  p.seed = 4;
  const World c = make_church(p);
  bool differs = c.primitives().size() != a.primitives().size();
  for (size_t i = 0; !differs && i < a.primitives().size(); ++i) {
    differs = a.primitives()[i].bounds().max != c.primitives()[i].bounds().max;
  }
  EXPECT_TRUE(differs);
}

TEST(World, ChurchHasTheExpectedShape) {
  const World church = make_church({});
  const Aabb b = church.bounds();
  EXPECT_GE(b.max.z(), 10.0);
  EXPECT_LE(b.max.z(), 20.0);
  // From the nave centre: vault crown straight up, floor straight down, pews around.
  const Vec3 o(15.3, 0.0, 2.0);
  EXPECT_NEAR(church.cast(o, Vec3::UnitZ(), 50.0), 13.0, 1e-6);  // 10 m spring + 5 m radius
  EXPECT_NEAR(church.cast(o, -Vec3::UnitZ(), 50.0), 2.0, 1e-6);
  // Looking out of the west door along the centre line: no return.
  EXPECT_TRUE(std::isinf(church.cast({2.0, 0.0, 1.5}, -Vec3::UnitX(), 100.0)));
  // Labels name the parts.
  int pews = 0, pillars = 0;
  for (const auto& p : church.primitives()) {
    pews += p.label == "pew";
    pillars += p.label == "pillar";
  }
  EXPECT_GT(pews, 40);
  EXPECT_EQ(pillars, 10);
}

TEST(World, VoxelizedChurchMatchesExactRanges) {
  const World church = make_church({});
  const OccupancyMap map = church.voxelize(0.10);
  Points o(1, 3), dirs(720, 3);
  o << 12.0, 1.0, 2.0;
  for (int i = 0; i < 720; ++i)
    dirs.row(i) << std::cos(i * M_PI / 360), std::sin(i * M_PI / 360), 0.05;
  const RayHits exact = church.cast_rays(o, dirs, 40.0);
  const RayHits voxel = map.cast_rays(o, dirs, 40.0);
  std::vector<double> gaps;
  for (int i = 0; i < 720; ++i) {
    if (!std::isfinite(exact.range_m[i])) continue;
    // Voxels cover the solids they touch: the voxel range is never longer, and the exact hit
    // point, nudged 1 mm into the surface, lies in an occupied voxel.
    EXPECT_GE(exact.range_m[i] - voxel.range_m[i], -1e-9) << i;
    const Vec3 d = dirs.row(i).normalized().transpose();
    Points inside(1, 3);
    inside.row(0) = exact.hit_map.row(i) + 1e-3 * d.transpose();
    EXPECT_EQ(map.occupancy(inside)[0], 1) << i;
    gaps.push_back(exact.range_m[i] - voxel.range_m[i]);
  }
  ASSERT_GT(gaps.size(), 600u);
  std::nth_element(gaps.begin(), gaps.begin() + gaps.size() / 2, gaps.end());
  EXPECT_LT(gaps[gaps.size() / 2], 0.10);  // median overshoot below one voxel
}

TEST(World, RejectsBadShapes) {
  EXPECT_THROW(Primitive::make_box({0, 0, 0}, {1, -1, 1}), std::invalid_argument);
  EXPECT_THROW(Primitive::make_cylinder({0, 0, 0}, 3, 1.0, 0, 1), std::invalid_argument);
  EXPECT_THROW(Primitive::make_sphere_shell({0, 0, 0}, -1.0, 0.1), std::invalid_argument);
  EXPECT_THROW(World({}), std::invalid_argument);
  ChurchParams p;
  p.bays = 1;
  EXPECT_THROW(make_church(p), std::invalid_argument);
}

TEST(World, GridWalkFindsTheNearestOfAllSolids) {
  // The grid's leaps across empty boxes and its memory of solids already tested must give
  // exactly the nearest hit over every primitive, whatever the ray: inside or outside the
  // world's bounds, along a coordinate axis or not, passing glass and thin solids or not.
  const World church = make_church();
  const Aabb b = church.bounds();
  Rng rng(11);
  int hits = 0;
  for (int k = 0; k < 4000; ++k) {
    const Vec3 o(rng.uniform(b.min.x() - 2, b.max.x() + 2),
                 rng.uniform(b.min.y() - 2, b.max.y() + 2),
                 rng.uniform(b.min.z() - 1, b.max.z() + 1));
    Vec3 d(rng.normal(), rng.normal(), rng.normal());
    if (k % 4 == 1) d[k % 3] = 0.0;  // parallel to one pair of faces
    if (k % 8 == 3) d = Vec3::Unit(k % 3) * (k % 16 < 8 ? 1.0 : -1.0);  // along an axis
    d.normalize();
    const uint8_t pass = k % 2 ? material_bit(Material::kGlass) | material_bit(Material::kThin) : 0;
    double nearest = std::numeric_limits<double>::infinity();
    for (const auto& p : church.primitives()) {
      if (!(pass & material_bit(p.material))) nearest = std::min(nearest, p.intersect(o, d, 30.0));
    }
    int index = -2;
    const double r = church.cast(o, d, 30.0, &index, pass);
    if (std::isinf(nearest)) {
      EXPECT_TRUE(std::isinf(r)) << "ray " << k;
      EXPECT_EQ(index, -1);
    } else {
      ++hits;
      EXPECT_EQ(r, nearest) << "ray " << k;
      ASSERT_GE(index, 0);
      EXPECT_EQ(church.primitives()[size_t(index)].intersect(o, d, 30.0), nearest);
    }
  }
  EXPECT_GT(hits, 2000);  // most rays start inside the church and end on a solid
}

namespace {

// Nearest hit over every primitive of `world`, the grid's answer must equal it.
void expect_nearest_of_all(const World& world, const Vec3& o, const Vec3& d, double t_max,
                           uint8_t pass) {
  double nearest = std::numeric_limits<double>::infinity();
  for (const auto& p : world.primitives()) {
    if (!(pass & material_bit(p.material))) nearest = std::min(nearest, p.intersect(o, d, t_max));
  }
  const double r = world.cast(o, d, t_max, nullptr, pass);
  if (std::isinf(nearest))
    EXPECT_TRUE(std::isinf(r)) << o.transpose() << " | " << d.transpose();
  else
    EXPECT_EQ(r, nearest) << o.transpose() << " | " << d.transpose();
}

}  // namespace

TEST(World, RaysGrazingVoxelEdgesEndAndFindTheNearestSolid) {
  // Voxel worlds put many faces on shared planes; rays that start on those planes and run
  // along them, or nearly so (direction components of 1e-17), must not miss a solid.
  const World voxels = voxel_world(make_church().voxelize(0.2), "church voxels");
  const Aabb b = voxels.bounds();
  Rng rng(4);
  const double tiny[] = {0.0, 1e-17, -1e-17, 9.18e-17, -9.18e-17};
  for (int k = 0; k < 1500; ++k) {
    // Origins on the voxel lattice (0.2 m) or 0.04 m off it, inside the bounds.
    Vec3 o;
    for (int a = 0; a < 3; ++a) {
      o[a] = b.min[a] + 0.2 * std::floor(rng.uniform(1.0, (b.max[a] - b.min[a]) / 0.2 - 1.0)) +
             (k % 3 == 0 ? 0.04 : 0.0);
    }
    Vec3 d(rng.normal(), rng.normal(), rng.normal());
    d[k % 3] = tiny[k % 5];
    if (k % 7 == 0) d[(k + 1) % 3] = tiny[(k / 7) % 5];
    d.normalize();
    expect_nearest_of_all(voxels, o, d, 60.0, material_bit(Material::kGlass));
  }
}

TEST(World, GrazingRayInTheGeb079OctreeEnds) {
  const std::string path = dronument::testing::geb079_path();
  if (path.empty())
    GTEST_SKIP() << "geb079.bt not found (set DRONUMENT_DATA or install liboctomap-dev)";
  const World geb079 = voxel_world(OccupancyMap::load(path), "geb079");
  // A survey beam that once walked to and fro between two empty boxes without end.
  expect_nearest_of_all(geb079, Vec3(23.0, -6.28, 1.16),
                        Vec3(-9.1848509936051509e-17, -0.5, -0.8660254037844386), 120.0,
                        material_bit(Material::kGlass));
}
