// SPDX-License-Identifier: BSD-3-Clause
#include <gtest/gtest.h>

#include <cmath>

#include "dronument/estimation/inertial_navigator.hpp"
#include "dronument/estimation/odometry.hpp"
#include "dronument/mcl/global_localizer.hpp"
#include "dronument/mcl/mcl.hpp"
#include "dronument/mcl/scan_matcher.hpp"
#include "dronument/refinement/scan_target.hpp"

namespace dronument {
namespace {

// A closed 10 x 8 x 4 m box room: walls, floor and ceiling occupied, the inside free; with an
// L-shaped pillar unless `symmetric` (then a half turn about the room's centre maps it onto
// itself).
OccupancyMap box_room(bool symmetric = false) {
  OccupancyMap map(0.1);
  std::vector<Vec3> occupied, free;
  for (double x = -0.05; x <= 10.05; x += 0.1)
    for (double y = -0.05; y <= 8.05; y += 0.1)
      for (double z = -0.05; z <= 4.05; z += 0.1) {
        const bool wall = x < 0 || x > 10 || y < 0 || y > 8 || z < 0 || z > 4;
        (wall ? occupied : free).push_back({x, y, z});
      }
  // An L-shaped pillar so that the room is not symmetric.
  for (double z = 0.05; z < 4.0 && !symmetric; z += 0.1)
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

// The lidar endpoints of room_scan, heading frame.
std::vector<Vec3> endpoints(const BeamSet& beams) {
  std::vector<Vec3> out;
  for (size_t i = 0; i < beams.size(); ++i)
    if (beams.weight[i] == 1.0f && std::isfinite(beams.range_m[i]))
      out.push_back(beams.offset_h[i] + beams.range_m[i] * beams.dir_h[i]);
  return out;
}

TEST(CorrelativeMatcher, FindsThePoseAndItsTwinInASymmetricRoom) {
  const Pose4 truth{{3.5, 3.6, 1.5}, 0.4};  // the pillar 2 m away, in view
  const OccupancyMap asymmetric = box_room();
  MclParams params;
  params.max_height_m = 3.0;
  const MonteCarloLocalizer mcl(asymmetric, params, 1);
  const CorrelativeMatcher matcher(mcl.field(), mcl.flight_space());
  const std::vector<Vec3> points = endpoints(room_scan(truth, asymmetric.ray_caster()));
  const std::vector<Hypothesis> found = matcher.search(points, 1.5, std::nan(""));
  ASSERT_GE(found.size(), 2u);
  EXPECT_LT((found[0].pose.p.head<2>() - truth.p.head<2>()).norm(), 0.1);
  EXPECT_LT(std::abs(wrap_angle(found[0].pose.yaw - truth.yaw)), 0.035);
  EXPECT_NEAR(found[0].pose.p.z(), 1.5, 0.35);
  for (size_t k = 1; k < found.size(); ++k) EXPECT_LE(found[k].score, found[0].score);
  // The pillar breaks the half-turn symmetry: the twin pose fits clearly worse.
  const Pose4 twin{{10.0 - truth.p.x(), 8.0 - truth.p.y(), 1.5}, wrap_angle(truth.yaw + M_PI)};
  EXPECT_LT(matcher.refine(points, twin).score, found[0].score - 5.0);

  // Without the pillar the twin explains the scan as well: both come out on top.
  const OccupancyMap symmetric = box_room(true);
  const MonteCarloLocalizer mcl2(symmetric, params, 1);
  const CorrelativeMatcher matcher2(mcl2.field(), mcl2.flight_space());
  const std::vector<Vec3> points2 = endpoints(room_scan(truth, symmetric.ray_caster()));
  const std::vector<Hypothesis> both = matcher2.search(points2, 1.5, std::nan(""));
  ASSERT_GE(both.size(), 2u);
  const auto near = [](const Hypothesis& h, const Pose4& p) {
    return (h.pose.p.head<2>() - p.p.head<2>()).norm() < 0.15 &&
           std::abs(wrap_angle(h.pose.yaw - p.yaw)) < 0.05;
  };
  EXPECT_TRUE((near(both[0], truth) && near(both[1], twin)) ||
              (near(both[0], twin) && near(both[1], truth)));
  EXPECT_NEAR(both[0].score, both[1].score, 2.0);
  EXPECT_THROW(matcher.search({}, 1.5, 1.5), std::invalid_argument);
  MatcherParams bad;
  bad.coarse_xy_m = 0.0;
  EXPECT_THROW(CorrelativeMatcher(mcl.field(), mcl.flight_space(), bad), std::invalid_argument);
}

// A level vehicle hovering at `truth`, fed IMU at rest, the down rangefinder and room scans for
// `seconds`; the MCL's estimates.
std::vector<GlobalEstimate> hover(const OccupancyMap& map, const Pose4& truth,
                                  GlobalLocalizerParams params, double seconds) {
  params.mcl.max_height_m = 3.0;
  params.lidar.p_body_m.setZero();
  params.global_particles = 20000;
  GlobalLocalizer loc(map, params, 5);
  const RayCaster& caster = map.ray_caster();
  for (int k = 0; k <= int(seconds * 100); ++k) {
    const double t = 0.01 * k;
    loc.add_range(t, false, truth.p.z());
    loc.add_odometry(t, truth);
    if (k % 10 == 0) {
      std::vector<float> ranges(360);
      for (int i = 0; i < 360; ++i) {
        const double a = -M_PI + i * M_PI / 180.0;
        ranges[size_t(i)] = float(
            caster.cast(truth.p, rot_z(truth.yaw) * Vec3(std::cos(a), std::sin(a), 0.0), 25.0));
      }
      loc.add_scan(t, ranges, -M_PI, M_PI / 180.0, 0.0);
    }
  }
  return loc.estimates();
}

TEST(GlobalLocalizer, ASymmetricRoomIsAmbiguousNeverConverged) {
  const Pose4 truth{{6.3, 2.7, 1.5}, 0.4};
  const std::vector<GlobalEstimate> twin_room = hover(box_room(true), truth, {}, 8.0);
  int ambiguous = 0;
  for (const GlobalEstimate& g : twin_room) {
    EXPECT_NE(g.mcl.status, MclStatus::kConverged) << "at " << g.t_s << " s";
    if (g.mcl.status == MclStatus::kAmbiguous) {
      ++ambiguous;
      EXPECT_GE(g.hypotheses.size(), 2u);
    }
  }
  EXPECT_GT(ambiguous, 0);
  // The same hover without the check claims one of the twins.
  GlobalLocalizerParams unchecked;
  unchecked.check_ambiguity = false;
  EXPECT_EQ(hover(box_room(true), truth, unchecked, 8.0).back().mcl.status, MclStatus::kConverged);
  // With the pillar it converges, on the truth.
  const GlobalEstimate last = hover(box_room(), truth, {}, 8.0).back();
  EXPECT_EQ(last.mcl.status, MclStatus::kConverged);
  EXPECT_LT((last.mcl.pose.p.head<2>() - truth.p.head<2>()).norm(), 0.1);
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
