// SPDX-License-Identifier: BSD-3-Clause
#include <gtest/gtest.h>

#include <cmath>

#include "dronument/estimation/inertial_navigator.hpp"
#include "dronument/estimation/odometry.hpp"
#include "dronument/mcl/global_localizer.hpp"
#include "dronument/mcl/mcl.hpp"
#include "dronument/refinement/scan_target.hpp"

namespace dronument {
namespace {

// A closed 10 x 8 x 4 m box room: walls, floor and ceiling occupied, the inside free.
OccupancyMap box_room() {
  OccupancyMap map(0.1);
  std::vector<Vec3> occupied, free;
  for (double x = -0.05; x <= 10.05; x += 0.1)
    for (double y = -0.05; y <= 8.05; y += 0.1)
      for (double z = -0.05; z <= 4.05; z += 0.1) {
        const bool wall = x < 0 || x > 10 || y < 0 || y > 8 || z < 0 || z > 4;
        (wall ? occupied : free).push_back({x, y, z});
      }
  // An L-shaped pillar so that the room is not symmetric.
  for (double z = 0.05; z < 4.0; z += 0.1)
    for (double x = 2.05; x < 2.6; x += 0.1)
      occupied.push_back({x, 5.55, z}), occupied.push_back({x + 0.5, 5.55, z});
  map.insert_free(Eigen::Map<const Points>(free.data()->data(), Eigen::Index(free.size()), 3));
  map.insert_occupied(
      Eigen::Map<const Points>(occupied.data()->data(), Eigen::Index(occupied.size()), 3));
  return map;
}

// 36 horizontal beams and a down rangefinder from `p`, ranges to the room's walls or floor.
BeamSet room_scan(const Pose4& pose, const RayCaster& caster) {
  BeamSet beams;
  for (int i = 0; i < 36; ++i) {
    const double a = -M_PI + i * M_PI / 18;
    const Vec3 d_h(std::cos(a), std::sin(a), 0.0);
    const Vec3 d_map = rot_z(pose.yaw) * d_h;
    beams.add(Vec3::Zero(), d_h, caster.cast(pose.p, d_map, 25.0));
  }
  beams.add(Vec3::Zero(), -Vec3::UnitZ(), caster.cast(pose.p, -Vec3::UnitZ(), 25.0), 3.0f);
  return beams;
}

TEST(Kld, BoundGrowsWithBinsAndMatchesFox) {
  EXPECT_EQ(MonteCarloLocalizer::kld_bound(1, 0.05, 2.326), 1);
  const double k = 99, a = 2.0 / (9.0 * k);
  EXPECT_NEAR(MonteCarloLocalizer::kld_bound(100, 0.05, 2.326),
              k / 0.1 * std::pow(1 - a + std::sqrt(a) * 2.326, 3), 1.0);
  EXPECT_LT(MonteCarloLocalizer::kld_bound(10, 0.05, 2.326),
            MonteCarloLocalizer::kld_bound(100, 0.05, 2.326));
}

TEST(Pose4, ComposeAndInverseUndoEachOther) {
  const Pose4 a{{1.0, 2.0, 0.5}, 0.7}, b{{-0.3, 0.4, 0.1}, -1.2};
  const Pose4 back = a.compose(b).compose(b.inverse());
  EXPECT_LT((back.p - a.p).norm(), 1e-12);
  EXPECT_NEAR(back.yaw, a.yaw, 1e-12);
}

TEST(InertialNavigator, StaysPutAtRestAndFollowsAConstantTurn) {
  InertialNavigator nav;
  nav.initialize(0.0, Vec3(0, 0, 9.80665), 0.3, Vec3(1, 2, 3), 0.1, 0.1);
  for (int k = 1; k <= 1000; ++k) nav.propagate(k * 0.01, Vec3(0, 0, 0.1), Vec3(0, 0, 9.80665));
  EXPECT_LT((nav.p_world() - Vec3(1, 2, 3)).norm(), 1e-6);
  EXPECT_NEAR(wrap_angle(nav.yaw_rad() - (0.3 + 1.0)), 0.0, 1e-6);  // 0.1 rad/s for 10 s
  EXPECT_THROW(nav.propagate(5.0, Vec3::Zero(), Vec3(0, 0, 9.8)), std::invalid_argument);
}

TEST(LikelihoodField, BestAtSurfacesAndPenalizesSolidPositions) {
  const OccupancyMap map = box_room();
  const LikelihoodField field(map);
  EXPECT_NEAR(field.log_likelihood(Vec3(5.0, -0.05, 2.0)), 0.0,
              1e-3);  // in a wall voxel: log(z_hit + z_rand)
  EXPECT_NEAR(field.log_likelihood(Vec3(5.0, 0.05, 2.0)),
              std::log(0.95 * std::exp(-0.5 * 0.1 * 0.1 / (0.15 * 0.15)) + 0.05), 0.01);
  EXPECT_NEAR(field.log_likelihood(Vec3(5.0, 4.0, 2.0)), std::log(0.05), 0.01);  // 2 m from any
  EXPECT_EQ(field.position_penalty(Vec3(5.0, 4.0, 2.0)), 0.0f);
  EXPECT_LT(field.position_penalty(Vec3(5.0, -0.05, 2.0)), -10.0f);
}

TEST(Mcl, TrackedEstimateStaysOnTheTruthAndGlobalSearchFindsIt) {
  const OccupancyMap map = box_room();
  const Pose4 truth{{6.3, 2.7, 1.5}, 0.4};
  const BeamSet beams = room_scan(truth, map.ray_caster());
  MclParams params;
  params.max_height_m = 3.0;
  MonteCarloLocalizer mcl(map, params, 1);
  mcl.init_pose({{6.5, 2.5, 1.5}, 0.35}, Eigen::Vector4d(0.2, 0.2, 0.05, 0.05), 2000);
  for (int k = 0; k < 30; ++k) {
    mcl.predict({Vec3::Zero(), 0.0}, 0.1);
    mcl.update(beams, 1.5);
  }
  EXPECT_LT((mcl.estimate().pose.p - truth.p).norm(), 0.1);
  EXPECT_LT(std::abs(wrap_angle(mcl.estimate().pose.yaw - truth.yaw)), 0.03);
  EXPECT_EQ(mcl.estimate().status, MclStatus::kConverged);
  mcl.init_global(20000, 1.5);
  for (int k = 0; k < 40; ++k) {
    mcl.predict({Vec3::Zero(), 0.0}, 0.1);
    mcl.update(beams, 1.5);
  }
  EXPECT_LT((mcl.estimate().pose.p - truth.p).norm(), 0.2);
  EXPECT_LT(std::abs(wrap_angle(mcl.estimate().pose.yaw - truth.yaw)), 0.05);
  BeamSet empty;
  EXPECT_THROW(mcl.update(empty), std::invalid_argument);
}

TEST(GlobalLocalizer, OdometryInsteadOfImusTracksSparseScans) {
  // A level vehicle crossing the room with one 360-beam scan every 0.5 m and odometry poses in a
  // frame of its own (rotated and shifted from the map's) at 50 Hz.
  const OccupancyMap map = box_room();
  const RayCaster& caster = map.ray_caster();
  GlobalLocalizerParams params;
  params.mcl.max_height_m = 3.0;
  params.lidar.p_body_m.setZero();
  GlobalLocalizer loc(map, params, 3);
  const Pose4 odom_from_map{{-4.0, 1.0, 0.0}, 0.8};
  const auto truth = [](double t) { return Pose4{{2.0 + 0.5 * t, 2.0 + 0.2 * t, 1.5}, 0.1 * t}; };
  loc.set_initial_pose(truth(0.0), Eigen::Vector4d(0.1, 0.1, 0.05, 0.03), 3000);
  for (int k = 0; k <= 500; ++k) {
    const double t = 0.02 * k;
    loc.add_range(t, false, 1.5);
    loc.add_odometry(t, odom_from_map.compose(truth(t)));
    if (k % 50 == 0) {
      std::vector<float> ranges(360);
      const Pose4 pose = truth(t);
      for (int i = 0; i < 360; ++i) {
        const double a = -M_PI + i * M_PI / 180.0;
        ranges[size_t(i)] =
            float(caster.cast(pose.p, rot_z(pose.yaw) * Vec3(std::cos(a), std::sin(a), 0.0), 25.0));
      }
      loc.add_scan(t, ranges, -M_PI, M_PI / 180.0, 0.0);
    }
  }
  ASSERT_GE(loc.estimates().size(), 10u);
  const GlobalEstimate& last = loc.estimates().back();
  EXPECT_EQ(last.mcl.status, MclStatus::kConverged);
  EXPECT_LT((last.mcl.pose.p.head<2>() - truth(last.t_s).p.head<2>()).norm(), 0.1);
  EXPECT_LT(std::abs(wrap_angle(last.mcl.pose.yaw - truth(last.t_s).yaw)), 0.03);
  EXPECT_TRUE(loc.external_odometry());
  EXPECT_THROW(loc.add_imu(20.0, Vec3::Zero(), Vec3(0, 0, 9.81)), std::invalid_argument);
  EXPECT_THROW(loc.add_odometry(5.0, Pose4{}), std::invalid_argument);  // time went backwards
}

TEST(Odometry, ExternalPosesAreKeptAndInterpolated) {
  Odometry odo;
  odo.set(1.0, {{0.0, 0.0, 0.0}, 0.0});
  odo.set(2.0, {{1.0, 2.0, 0.0}, 0.4});
  const Pose4 mid = odo.at(1.5);
  EXPECT_NEAR(mid.p.x(), 0.5, 1e-12);
  EXPECT_NEAR(mid.p.y(), 1.0, 1e-12);
  EXPECT_NEAR(mid.yaw, 0.2, 1e-12);
  EXPECT_THROW(odo.set(1.5, Pose4{}), std::invalid_argument);
}

TEST(ScanTarget, TheZBufferHidesWhatThePillarHidesLikeOctreeRays) {
  const OccupancyMap map = box_room();
  const Points q = map.occupied_voxel_centers();
  const Vec3 sensor(2.3, 3.0, 1.5), up = Vec3::UnitZ();
  TargetParams params;
  params.point_radius_m = 0.1;
  const IndexVector slab = slab_points(q, sensor, up, params);
  ASSERT_GT(slab.size(), 100);
  Points q_pla(slab.size(), 3);
  for (Eigen::Index k = 0; k < slab.size(); ++k) q_pla.row(k) = q.row(slab[k]);
  const MaskVector fast = visible_mask(q_pla, sensor, up, params);
  const MaskVector ref = visible_mask_octomap(map, q_pla, sensor, params);
  Eigen::Index agree = 0, hidden_wall = 0, seen_wall = 0;
  for (Eigen::Index k = 0; k < q_pla.rows(); ++k) {
    agree += fast[k] == ref[k];
    // The wall y = 8 straight behind the pillar (x 2.0-3.1 at y 5.55) is hidden from the sensor.
    if (q_pla(k, 1) > 8.0 && std::abs(q_pla(k, 0) - 2.5) < 0.3)
      (fast[k] ? seen_wall : hidden_wall)++;
  }
  EXPECT_GT(double(agree) / double(q_pla.rows()), 0.9);
  EXPECT_GT(hidden_wall, 5);
  EXPECT_EQ(seen_wall, 0);
}

}  // namespace
}  // namespace dronument
