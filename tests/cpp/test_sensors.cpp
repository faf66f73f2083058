// SPDX-License-Identifier: BSD-3-Clause
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "dronument/sensors/sensors.hpp"
#include "rooms.hpp"

using namespace dronument;

namespace {

// Constant acceleration `a` (from rest at p0) and constant yaw, over [0, 2] s.
Trajectory constant(const Vec3& p0, const Vec3& a, double yaw = 0.0, bool level = false) {
  const int n = 201;
  VecX t = VecX::LinSpaced(n, 0.0, 2.0), yaw_v = VecX::Constant(n, yaw);
  Points p(n, 3), v(n, 3), acc(n, 3);
  for (int i = 0; i < n; ++i) {
    p.row(i) = (p0 + 0.5 * a * t[i] * t[i]).transpose();
    v.row(i) = (a * t[i]).transpose();
    acc.row(i) = a.transpose();
  }
  return Trajectory(t, p, v, acc, yaw_v, level);
}

// A lidar without noise or dropouts, mounted at the body's origin.
LidarParams exact_lidar_at_body_origin() {
  LidarParams params;
  params.noise_fraction = 0.0;
  params.dropout_probability = 0.0;
  params.mount.p_body_m.setZero();
  return params;
}

}  // namespace

TEST(Sensors, LevelScanMatchesAnalyticRanges) {
  const World room = dronument::testing::box_room(false);
  const Scene scene(room);
  LidarParams params;
  params.noise_fraction = 0.0;
  params.dropout_probability = 0.0;
  const LidarScans scans =
      simulate_lidar(constant({3, 2, 1.5}, Vec3::Zero()), scene, params, 0.0, 0.2, 1);
  ASSERT_EQ(scans.stamp_s.size(), 4);
  EXPECT_NEAR(scans.time_increment_s, 1.0 / 16000.0, 1e-12);
  for (int i = 0; i < params.beams; ++i) {
    const double a = scans.angle_min_rad + i * scans.angle_increment_rad;
    const double dx = std::cos(a), dy = std::sin(a);
    const double tx = dx > 1e-12 ? 7.0 / dx : dx < -1e-12 ? -3.0 / dx : INFINITY;
    const double ty = dy > 1e-12 ? 4.0 / dy : dy < -1e-12 ? -2.0 / dy : INFINITY;
    EXPECT_NEAR(scans.range_m(2, i), std::min(tx, ty), 1e-4) << i;
  }
}

TEST(Sensors, ScanPlaneTiltsWithPitch) {
  const World room = dronument::testing::box_room(false);
  const LidarParams params = exact_lidar_at_body_origin();
  const double pitch = 10.0 * M_PI / 180.0;  // accelerating forward tilts the nose down
  const Trajectory tilted =
      constant({3, 3, 1.0}, Vec3(Trajectory::kGravity * std::tan(pitch), 0, 0));
  const LidarScans scans = simulate_lidar(tilted, Scene(room), params, 0.0, 0.05, 2);
  const int forward = params.beams / 2;  // angle 0
  // Forward beam points down by the pitch: it meets the floor 1 / tan(10 deg) = 5.67 m ahead.
  EXPECT_NEAR(scans.range_m(0, forward), 1.0 / std::sin(pitch), 0.02);
}

TEST(Sensors, LevelVehicleKeepsItsScanPlaneAndFeelsItsAcceleration) {
  // The same forward acceleration on a level vehicle (a ground robot): no tilt, so the forward
  // beam meets the far wall, and the accelerometer reads the acceleration along the body's x.
  const World room = dronument::testing::box_room(false);
  const LidarParams params = exact_lidar_at_body_origin();
  const double a = Trajectory::kGravity * std::tan(10.0 * M_PI / 180.0);
  const Trajectory level = constant({3, 3, 1.0}, Vec3(a, 0, 0), 0.0, true);
  EXPECT_TRUE(level.level());
  const LidarScans scans = simulate_lidar(level, Scene(room), params, 0.0, 0.05, 2);
  EXPECT_NEAR(scans.range_m(0, params.beams / 2), 7.0, 0.01);
  ImuParams imu_params;
  imu_params.gyro_bias_initial = imu_params.accel_bias_initial = 0.0;
  imu_params.gyro_bias_walk = imu_params.accel_bias_walk = imu_params.misalignment_rad = 0.0;
  const ImuReadings imu = simulate_imu(level, imu_params, 0.0, 2.0, 5);
  const Eigen::RowVector3d f = imu.accel_mps2.colwise().mean();
  EXPECT_NEAR(f.x(), a, 0.01);
  EXPECT_NEAR(f.z(), Trajectory::kGravity, 0.01);
  EXPECT_NEAR(imu.gyro_rps.col(1).mean(), 0.0, 1e-3);
}

TEST(Sensors, RangefinderNoiseAndInvalidReadings) {
  const World room = dronument::testing::box_room(false);
  RangefinderParams down;
  const RangeReadings r =
      simulate_rangefinder(constant({5, 3, 1.5}, Vec3::Zero()), Scene(room), down, 0.0, 2.0, 3);
  ASSERT_EQ(r.stamp_s.size(), 200);
  const double mean = r.range_m.mean();
  const double sd = std::sqrt((r.range_m.array() - mean).square().mean());
  EXPECT_NEAR(mean, 1.42, 0.01);
  EXPECT_NEAR(sd, 0.025, 0.005);
  RangefinderParams up;
  up.up = true;
  up.max_range_m = 2.0;  // the ceiling is 2.5 m above: out of range
  const RangeReadings ru =
      simulate_rangefinder(constant({5, 3, 1.5}, Vec3::Zero()), Scene(room), up, 0.0, 0.5, 4);
  EXPECT_TRUE(ru.range_m.array().isNaN().all());
}

TEST(Sensors, ImuHoverReadsGravityWithTheConfiguredNoise) {
  ImuParams params;
  params.gyro_bias_initial = params.accel_bias_initial = params.gyro_bias_walk =
      params.accel_bias_walk = 0.0;
  params.misalignment_rad = 0.0;
  const ImuReadings imu = simulate_imu(constant({5, 3, 1.5}, Vec3::Zero()), params, 0.0, 2.0, 5);
  const Eigen::RowVector3d f = imu.accel_mps2.colwise().mean();
  EXPECT_NEAR(f.z(), Trajectory::kGravity, 0.01);
  const double expected = params.gyro_noise_density * std::sqrt(params.rate_hz);
  const double sd = std::sqrt(imu.gyro_rps.col(0).array().square().mean());
  EXPECT_NEAR(sd, expected, 0.2 * expected);
}

TEST(Sensors, DepthCameraAndWalkers) {
  const World room = dronument::testing::box_room(false);
  DepthCameraParams cam;
  cam.noise_fraction = 0.0;
  const DepthImages img =
      simulate_depth_camera(constant({3, 3, 2.0}, Vec3::Zero()), Scene(room), cam, 0.0, 0.2, 6);
  const int centre = (cam.height / 2) * cam.width + cam.width / 2;
  EXPECT_NEAR(img.depth_m(0, centre), 10.0 - 3.15, 1e-3);
  // A person walking under the vehicle shortens the down range from 2.92 m to about 1.17 m.
  Walker person{Vec3(5, 3, 0), Vec3(5, 3, 0), 0.0, 0.25, 1.75};
  const RangeReadings r = simulate_rangefinder(
      constant({5, 3, 3.0}, Vec3::Zero()), Scene(room, {person}), RangefinderParams{}, 0.0, 0.5, 7);
  EXPECT_NEAR(r.range_m.mean(), 3.0 - 0.08 - 1.75, 0.02);
}

TEST(Sensors, RandomEngineIsTheStandardMersenneTwister) {
  for (const uint64_t seed : {0ull, 1ull, 5489ull, 0xFFFFFFFFFFFFFFFFull}) {
    std::mt19937_64 standard(seed);
    Mt19937_64 ours(seed);
    for (int i = 0; i < 2000; ++i)
      ASSERT_EQ(ours(), standard()) << "seed " << seed << ", draw " << i;
  }
}

TEST(Sensors, SeveralImusReadAsEachAlone) {
  ImuParams params;
  const Trajectory tr = constant({5, 3, 1.5}, Vec3(0.3, -0.2, 0.1), 0.4);
  const std::vector<ImuReadings> imus = simulate_imus(tr, params, 0.0, 2.0, {4, 5, 6});
  ASSERT_EQ(imus.size(), 3u);
  for (size_t i = 0; i < imus.size(); ++i) {
    const ImuReadings alone = simulate_imu(tr, params, 0.0, 2.0, 4 + i);
    EXPECT_EQ(imus[i].stamp_s, alone.stamp_s);
    EXPECT_EQ(imus[i].gyro_rps, alone.gyro_rps);
    EXPECT_EQ(imus[i].accel_mps2, alone.accel_mps2);
    EXPECT_EQ(imus[i].R_body_imu, alone.R_body_imu);
  }
  EXPECT_NE(imus[0].gyro_rps, imus[1].gyro_rps);  // each its own noise
  params.gyro_noise_density = -1;
  EXPECT_THROW(simulate_imus(tr, params, 0.0, 2.0, {1}), std::invalid_argument);
}

TEST(Sensors, DustyCastIsTheSolidRangeThenDust) {
  const World room = dronument::testing::box_room(false);
  const Scene scene(room, {Walker{Vec3(5, 3, 0), Vec3(8, 3, 0), 1.0, 0.25, 1.75}}, Dust{0.3});
  Rng a(9), b(9), directions(10);
  int dusty = 0;
  for (int i = 0; i < 500; ++i) {
    const Vec3 d = Vec3(directions.normal(), directions.normal(), directions.normal()).normalized();
    const Vec3 o(2.0, 3.0, 1.0);
    const double solid = scene.solid_range(o, d, 25.0, 0.01 * i, 0);
    const double once = scene.cast(o, d, 25.0, 0.01 * i, 0, a);
    EXPECT_EQ(once, scene.with_dust(solid, 25.0, b));
    dusty += once < solid;
  }
  EXPECT_NEAR(dusty / 500.0, 0.3, 0.06);
}

TEST(Sensors, BadInputIsRejected) {
  const World room = dronument::testing::box_room(false);
  LidarParams bad;
  bad.rate_hz = -1.0;
  EXPECT_THROW(simulate_lidar(constant({3, 3, 1}, Vec3::Zero()), Scene(room), bad, 0.0, 1.0, 1),
               std::invalid_argument);
  VecX t(3);
  t << 0.0, 1.0, 0.5;  // time going backwards
  Points p = Points::Zero(3, 3);
  EXPECT_THROW(Trajectory(t, p, p, p, VecX::Zero(3)), std::invalid_argument);
}
