// SPDX-License-Identifier: BSD-3-Clause
// Local refinement and fusion: the ICP and its rejectors, the scan pre-processing, the vertical
// estimate and the Kalman filter, each against a case whose answer is known.
#include <gtest/gtest.h>

#include <cmath>

#include "dronument/core/random.hpp"
#include "dronument/estimation/pose_filter.hpp"
#include "dronument/map/occupancy_map.hpp"
#include "dronument/refinement/bundle.hpp"
#include "dronument/refinement/icp2d.hpp"
#include "dronument/refinement/vertical.hpp"

namespace dronument {
namespace {

// Points every 2 cm on the outline of a 10 x 6 m room with an L-shaped pillar (not symmetric).
std::vector<Vec2> room_outline() {
  std::vector<Vec2> pts;
  auto segment = [&](Vec2 a, Vec2 b) {
    const int n = int((b - a).norm() / 0.02);
    for (int i = 0; i <= n; ++i) pts.push_back(a + (b - a) * (double(i) / n));
  };
  segment({0, 0}, {10, 0});
  segment({10, 0}, {10, 6});
  segment({10, 6}, {0, 6});
  segment({0, 6}, {0, 0});
  segment({3, 2}, {4, 2});
  segment({3, 2}, {3, 3.5});
  return pts;
}

// A scan of the outline from `pose` (x, y, yaw), in the scanner's frame: every third point,
// with range noise, plus `outliers` random points (people, dust).
std::vector<Vec2> scan_of(const std::vector<Vec2>& outline, const Pose2& pose, double noise_m,
                          int outliers, uint64_t seed) {
  Rng rng(seed);
  const double c = std::cos(pose.z()), s = std::sin(pose.z());
  std::vector<Vec2> out;
  for (size_t i = 0; i < outline.size(); i += 3) {
    const Vec2 d = outline[i] - pose.head<2>();
    const Vec2 local(c * d.x() + s * d.y(), -s * d.x() + c * d.y());
    out.push_back(local * (1.0 + noise_m * rng.normal() / std::max(local.norm(), 1e-3)));
  }
  for (int k = 0; k < outliers; ++k) out.emplace_back(rng.uniform(-3, 3), rng.uniform(-2, 2));
  return out;
}

TEST(Icp2d, RecoversAnOffsetPose) {
  const auto outline = room_outline();
  const IcpTarget target(outline, 0.05, 0.15, 0.3);
  const Pose2 truth(6.0, 3.5, 0.3);
  const auto scan = scan_of(outline, truth, 0.01, 0, 1);
  const IcpResult r = icp2d(scan, target, truth + Pose2(0.12, -0.08, 0.03), IcpParams{});
  ASSERT_TRUE(r.valid());
  EXPECT_LT((r.pose.head<2>() - truth.head<2>()).norm(), 0.01);
  EXPECT_LT(std::abs(r.pose.z() - truth.z()), 0.003);
  EXPECT_GT(r.inlier_share, 0.8);
  EXPECT_LT(r.eps_m2, 0.01 * 0.01 * 4);
}

TEST(Icp2d, ConvergesAlongACorridorClosedByFarWalls) {
  // A 4 m wide, 30 m long nave: only the end walls, 13 and 17 m away, fix x. Point-to-point
  // steps along x shrink below the epsilon long before the optimum; the point-to-line steps
  // reach it. Without the end walls x is left at the guess and its variance stays large.
  std::vector<Vec2> outline;
  auto segment = [&](Vec2 a, Vec2 b) {
    const int n = int((b - a).norm() / 0.02);
    for (int i = 0; i <= n; ++i) outline.push_back(a + (b - a) * (double(i) / n));
  };
  segment({0, -2}, {30, -2});
  segment({0, 2}, {30, 2});
  const std::vector<Vec2> sides = outline;
  segment({0, -2}, {0, 2});
  segment({30, -2}, {30, 2});
  const Pose2 truth(13.0, 0.3, 0.05), guess = truth + Pose2(0.05, -0.03, 0.003);
  const auto scan = scan_of(outline, truth, 0.01, 0, 3);
  std::vector<double> weights;  // inverse range variances: far walls weigh little
  for (const Vec2& p : scan) weights.push_back(1.0 / (1e-4 + 1e-4 * p.squaredNorm()));
  const IcpTarget target(outline, 0.05, 0.15, 0.5);
  const IcpResult r = icp2d(scan, target, guess, IcpParams{}, &weights);
  ASSERT_TRUE(r.valid());
  EXPECT_LT(std::abs(r.pose.x() - truth.x()), 0.01);
  EXPECT_LT(std::abs(r.pose.y() - truth.y()), 0.01);
  EXPECT_LT(3.0 * std::sqrt(r.covariance(0, 0)), 0.2);
  IcpParams point_to_point;
  point_to_point.point_to_line_steps = 0;
  const IcpResult p2p = icp2d(scan, target, guess, point_to_point, &weights);
  EXPECT_GT(std::abs(p2p.pose.x() - truth.x()),
            3.0 * std::abs(r.pose.x() - truth.x()));  // the failure this guards against

  const IcpTarget open(sides, 0.05, 0.15, 0.5);
  const auto open_scan = scan_of(sides, truth, 0.01, 0, 4);
  const IcpResult d = icp2d(open_scan, open, guess, IcpParams{});
  ASSERT_TRUE(d.valid());
  EXPECT_NEAR(d.pose.x(), guess.x(), 0.05);  // nothing to move it
  EXPECT_GT(std::sqrt(d.covariance(0, 0)), 1.0);
  EXPECT_LT(std::abs(d.pose.y() - truth.y()), 0.01);
}

TEST(Icp2d, RejectorsKeepOutliersOut) {
  const auto outline = room_outline();
  const IcpTarget target(outline, 0.05, 0.15, 0.3);
  const Pose2 truth(6.0, 3.5, 0.3);
  const auto scan = scan_of(outline, truth, 0.01, 400, 2);  // about a third of the scan is clutter
  IcpParams none;
  none.ransac = false;
  none.one_to_one = false;
  none.median_factor = 1e9;
  none.min_inlier_share = 0.0;
  const IcpResult with = icp2d(scan, target, truth + Pose2(0.1, 0.05, -0.02), IcpParams{});
  const IcpResult without = icp2d(scan, target, truth + Pose2(0.1, 0.05, -0.02), none);
  EXPECT_LT((with.pose.head<2>() - truth.head<2>()).norm(), 0.01);
  EXPECT_LT(with.correspondences, without.correspondences);  // clutter near the walls was paired
  EXPECT_LE(with.eps_m2, without.eps_m2);
}

double mean_nees(const IcpParams& params, uint64_t seed) {
  const auto outline = room_outline();
  const IcpTarget target(outline, 0.05, 0.15, 0.3);
  Rng rng(seed);
  double sum = 0.0;
  int n = 0;
  while (n < 60) {
    const Pose2 truth(rng.uniform(2, 8), rng.uniform(1, 5), rng.uniform(-M_PI, M_PI));
    if ((truth.head<2>() - Vec2(3.5, 2.7)).norm() < 1.2) continue;
    const auto scan = scan_of(outline, truth, 0.02, 0, 100 + uint64_t(n));
    const IcpResult r = icp2d(scan, target, truth + Pose2(0.05, -0.05, 0.02), params);
    EXPECT_TRUE(r.valid());
    Eigen::Vector3d e = r.pose - truth;
    e.z() = std::remainder(e.z(), 2 * M_PI);
    sum += e.dot(r.covariance.inverse() * e);
    ++n;
  }
  return sum / n;
}

TEST(Icp2d, CovarianceIsConsistentOverSeededTrials) {
  // Mean NEES of a consistent 3-DoF estimate is 3. The point-to-line covariance alone is the
  // bound of an estimator that uses the normals; point-to-point pairs (from the raster, exact to
  // half a cell) scatter about twice as much, which the default inflation of 2 accounts for.
  // The floors (for map errors the residuals cannot show) are off here: the map is exact. The
  // starts are 7 cm and 1 degree off, farther than the pipeline's dead-reckoning guesses: the
  // steps must shrink further before the estimate has converged.
  IcpParams params;
  params.translation_epsilon_m = 1e-4;
  params.rotation_epsilon_rad = 2e-5;
  params.max_iterations = 100;
  params.covariance_floor_xy_m = 1e-9;
  params.covariance_floor_yaw_rad = 1e-9;
  const double nees = mean_nees(params, 7);
  EXPECT_GT(nees, 1.5);
  EXPECT_LT(nees, 4.5);
  IcpParams bare = params;
  bare.covariance_inflation = 1.0;
  EXPECT_GT(mean_nees(bare, 7), nees * 1.5);  // without it the covariance is too small
}

TEST(Icp2d, TooFewPointsIsReportedNotThrown) {
  const IcpTarget target(room_outline(), 0.05, 0.15, 0.3);
  const std::vector<Vec2> few = {{1, 1}, {2, 2}};
  const IcpResult r = icp2d(few, target, Pose2(5, 3, 0), IcpParams{});
  EXPECT_EQ(r.status, IcpStatus::kTooFewPoints);
  EXPECT_TRUE(r.pose.allFinite());
  IcpParams bad;
  bad.max_iterations = 0;
  EXPECT_THROW(icp2d(few, target, Pose2(5, 3, 0), bad), std::invalid_argument);
  EXPECT_THROW(icp2d(few, target, Pose2(NAN, 3, 0), IcpParams{}), std::invalid_argument);
}

TEST(IcpTarget, NearestIsWithinHalfACellOfExact) {
  const auto outline = room_outline();
  const IcpTarget target(outline, 0.05, 0.15, 0.3);
  Rng rng(3);
  for (int k = 0; k < 500; ++k) {
    const Vec2 q(rng.uniform(-0.2, 10.2), rng.uniform(-0.2, 6.2));
    double exact = 1e9;
    for (const Vec2& p : outline) exact = std::min(exact, (p - q).norm());
    double d2 = 0.0;
    const int j = target.nearest(q, 0.3, d2);
    if (exact < 0.2) {
      ASSERT_GE(j, 0);
      EXPECT_LE(std::sqrt(d2), exact + 0.0355);
    } else if (exact > 0.34) {
      EXPECT_LT(j, 0);
    }
  }
  // Normals of a straight wall point across it.
  int checked = 0;
  for (size_t i = 0; i < outline.size(); ++i) {
    if (outline[i].y() == 0.0 && outline[i].x() > 1 && outline[i].x() < 9) {
      EXPECT_NEAR(std::abs(target.normals()[i].y()), 1.0, 1e-6);
      ++checked;
    }
  }
  EXPECT_GT(checked, 100);
}

TEST(ScanReturns, DropsIsolatedAndOutOfRangeReturns) {
  std::vector<float> r(50, 5.0f);
  r[10] = 1.0f;  // dust: far from both neighbours
  r[20] = std::numeric_limits<float>::infinity();
  r[30] = 0.05f;  // below the minimum range
  r[40] = std::nanf("");
  const auto kept = scan_returns(r, BundleParams{});
  EXPECT_EQ(kept.size(), 46u);
  for (int i : kept) EXPECT_TRUE(i != 10 && i != 20 && i != 30 && i != 40);
}

TEST(ScanBundle, KeepsTheLastKScansAndSamplesThem) {
  BundleParams p;
  p.scans = 2;
  p.voxel_m = 0.1;
  ScanBundle bundle(p);
  for (int k = 0; k < 3; ++k) {
    std::vector<Vec3> pts;
    std::vector<float> ranges;
    for (int i = 0; i < 100; ++i) {
      pts.emplace_back(1.0 + 0.01 * i, double(k), 0.0);  // 1 m of wall per scan, 1 cm apart
      ranges.push_back(2.0f);
    }
    bundle.add(pts, ranges);
  }
  EXPECT_EQ(bundle.scans(), 2u);
  std::vector<Vec2> ref;
  std::vector<double> w;
  bundle.reference(Pose4{Vec3(1.0, 0.0, 0.0), M_PI / 2}, ref, w);
  EXPECT_GE(ref.size(), 20u);  // two scans of 1 m at 0.1 m squares
  EXPECT_LE(ref.size(), 22u);
  ASSERT_EQ(w.size(), ref.size());
  EXPECT_NEAR(w[0], 1.0 / (0.01 * 0.01 + 0.02 * 0.02), 1e-6);  // 1 / (floor^2 + (1 % of 2 m)^2)
  for (const Vec2& q : ref) EXPECT_LT(q.x(), 2.5);  // in the reference pose's frame (turned)
}

// A 10 x 10 m room, 5 m high, with a 1 m table at (2..4, 2..4).
OccupancyMap hall() {
  OccupancyMap map(0.1);
  std::vector<Vec3> occupied, free;
  for (double x = -0.05; x <= 10.05; x += 0.1)
    for (double y = -0.05; y <= 10.05; y += 0.1)
      for (double z = -0.05; z <= 5.05; z += 0.1) {
        const bool solid = x < 0 || x > 10 || y < 0 || y > 10 || z < 0 || z > 5 ||
                           (x > 2 && x < 4 && y > 2 && y < 4 && z < 1.0);
        (solid ? occupied : free).push_back({x, y, z});
      }
  map.insert_free(Eigen::Map<const Points>(free.data()->data(), Eigen::Index(free.size()), 3));
  map.insert_occupied(
      Eigen::Map<const Points>(occupied.data()->data(), Eigen::Index(occupied.size()), 3));
  return map;
}

TEST(VerticalEstimate, FitsBothRangefindersAndFlagsObstacles) {
  const OccupancyMap map = hall();
  const RayCaster& caster = map.ray_caster();
  const Vec3 down(0, 0, -1), up(0, 0, 1), off_d(0, 0, -0.1), off_u(0, 0, 0.1);
  VerticalParams vp;
  // True height 2.0 m over the floor; the prediction is 0.1 m low. Floor surface at 0, ceiling
  // at 5 (voxel centres at -0.05 and 5.05, hit at the voxel's middle).
  const double truth = 2.0;
  const double r_down = truth - 0.1 + 0.05, r_up = 5.0 - truth - 0.1 + 0.05;
  VerticalResult r = estimate_z(caster, Vec3(7, 7, 1.9), off_d, down, r_down, off_u, up, r_up, vp);
  EXPECT_EQ(r.status, VerticalStatus::kBoth);
  EXPECT_NEAR(r.z_m, truth, 0.02);
  // A person under the vehicle: the down reading is 1.7 m short; only the up reading counts.
  r = estimate_z(caster, Vec3(7, 7, 2.0), off_d, down, r_down - 1.7, off_u, up, r_up, vp);
  EXPECT_TRUE(r.obstacle_below);
  EXPECT_EQ(r.status, VerticalStatus::kUp);
  EXPECT_NEAR(r.z_m, truth, 0.02);
  // Over the table (in the map): a short down reading is no obstacle.
  r = estimate_z(caster, Vec3(3, 3, 2.0), off_d, down, r_down - 1.0, off_u, up, r_up, vp);
  EXPECT_FALSE(r.obstacle_below);
  EXPECT_EQ(r.status, VerticalStatus::kBoth);
  // No ceiling return and a person below: nothing to measure with, z is propagated.
  r = estimate_z(caster, Vec3(7, 7, 2.0), off_d, down, r_down - 1.7, off_u, up, NAN, vp);
  EXPECT_EQ(r.status, VerticalStatus::kPropagated);
  EXPECT_DOUBLE_EQ(r.z_m, 2.0);
}

TEST(PoseFilter, PredictsWithOdometryAndFusesMeasurements) {
  PoseFilter f;
  f.init(0.0, Pose4{Vec3(1, 2, 3), M_PI / 2}, Eigen::Matrix4d::Identity() * 0.01);
  // 1 m forward in the heading frame is +y in the map at yaw 90 degrees.
  f.predict(1.0, Pose4{Vec3(1, 0, 0), 0.0});
  EXPECT_NEAR(f.pose().p.x(), 1.0, 1e-12);
  EXPECT_NEAR(f.pose().p.y(), 3.0, 1e-12);
  const double var_before = f.covariance()(0, 0);
  EXPECT_TRUE(
      f.update_planar(Eigen::Vector3d(1.1, 3.0, M_PI / 2), Eigen::Matrix3d::Identity() * 0.01));
  EXPECT_GT(f.pose().p.x(), 1.0);
  EXPECT_LT(f.pose().p.x(), 1.1);
  EXPECT_LT(f.covariance()(0, 0), var_before);
  EXPECT_TRUE(f.update_z(3.2, 1e-4));
  EXPECT_NEAR(f.pose().p.z(), 3.2, 0.01);
  // Yaw innovations wrap: a measurement at -179 degrees next to +179 is 2 degrees away.
  PoseFilter g;
  g.init(0.0, Pose4{Vec3::Zero(), M_PI - 0.01}, Eigen::Matrix4d::Identity() * 0.01);
  EXPECT_TRUE(g.update_planar(Eigen::Vector3d(0, 0, -M_PI + 0.01),
                              Eigen::Matrix3d::Identity() * 0.01, 9.0));
  EXPECT_NEAR(std::abs(g.pose().yaw), M_PI, 0.011);
  // A far-off fix fails the gate and leaves the state.
  EXPECT_FALSE(
      g.update_planar(Eigen::Vector3d(50, 0, 0), Eigen::Matrix3d::Identity() * 0.01, 25.0));
  EXPECT_NEAR(g.pose().p.x(), 0.0, 1e-12);
  EXPECT_FALSE(g.update_z(NAN, 1.0));
}

}  // namespace
}  // namespace dronument
