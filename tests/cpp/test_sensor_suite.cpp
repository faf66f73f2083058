// SPDX-License-Identifier: BSD-3-Clause
#include <cmath>
#include <cstring>
#include <limits>

#include <gtest/gtest.h>

#include "dronument/dynamics/multirotor.hpp"
#include "dronument/sensors/sensor_suite.hpp"
#include "rooms.hpp"

using namespace dronument;

namespace {

// Accelerating from rest at (3, 3, 1) and turning, over [0, 2] s.
Trajectory accelerating_turn() {
  const int n = 401;
  const VecX t = VecX::LinSpaced(n, 0.0, 2.0);
  const Vec3 a(0.6, -0.3, 0.2);
  Points p(n, 3), v(n, 3), acc(n, 3);
  VecX yaw(n);
  for (int i = 0; i < n; ++i) {
    p.row(i) = (Vec3(3, 3, 1) + 0.5 * a * t[i] * t[i]).transpose();
    v.row(i) = (a * t[i]).transpose();
    acc.row(i) = a.transpose();
    yaw[i] = 0.3 * t[i];
  }
  return Trajectory(t, p, v, acc, yaw);
}

template <typename Derived>
bool same_bytes(const Eigen::DenseBase<Derived>& a, const Eigen::DenseBase<Derived>& b) {
  using Scalar = typename Derived::Scalar;
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.derived().data(), b.derived().data(), sizeof(Scalar) * size_t(a.size())) ==
             0;
}

// Appends `from` to `to` row-wise.
template <typename M>
void append_rows(M& to, const M& from) {
  const Eigen::Index n = to.rows();
  to.conservativeResize(n + from.rows(), from.cols());
  to.bottomRows(from.rows()) = from;
}

void append(SensorMessages& all, const SensorMessages& m) {
  append_rows(all.lidar.stamp_s, m.lidar.stamp_s);
  append_rows(all.lidar.range_m, m.lidar.range_m);
  for (auto [to, from] :
       {std::pair{&all.range_down, &m.range_down}, std::pair{&all.range_up, &m.range_up}}) {
    append_rows(to->stamp_s, from->stamp_s);
    append_rows(to->range_m, from->range_m);
  }
  all.imu.resize(m.imu.size());
  for (size_t i = 0; i < m.imu.size(); ++i) {
    append_rows(all.imu[i].stamp_s, m.imu[i].stamp_s);
    append_rows(all.imu[i].gyro_rps, m.imu[i].gyro_rps);
    append_rows(all.imu[i].accel_mps2, m.imu[i].accel_mps2);
    append_rows(all.imu[i].gyro_bias_rps, m.imu[i].gyro_bias_rps);
    append_rows(all.imu[i].accel_bias_mps2, m.imu[i].accel_bias_mps2);
    all.imu[i].R_body_imu = m.imu[i].R_body_imu;
  }
  append_rows(all.depth.stamp_s, m.depth.stamp_s);
  append_rows(all.depth.depth_m, m.depth.depth_m);
}

BodyState state(double t, const Vec3& p, const Eigen::Quaterniond& q) {
  BodyState s;
  s.t_s = t;
  s.p_world = p;
  s.v_world = 2 * p;
  s.a_world = 3 * p;
  s.R_world_body = q.toRotationMatrix();
  s.omega_body = 4 * p;
  s.specific_force_body = 5 * p;
  return s;
}

}  // namespace

TEST(StateHistory, InterpolatesLinearlyAndSlerpsHalfway) {
  StateHistory h;
  const Eigen::Quaterniond q0 = Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond q1(Eigen::AngleAxisd(1.2, Vec3(1, 2, 3).normalized()));
  h.append(state(1.0, Vec3(0, 0, 0), q0));
  h.append(state(1.5, Vec3(2, -4, 6), q1));
  const BodyState s = h.at(1.25);
  EXPECT_TRUE(s.p_world.isApprox(Vec3(1, -2, 3)));
  EXPECT_TRUE(s.v_world.isApprox(Vec3(2, -4, 6)));
  EXPECT_TRUE(s.a_world.isApprox(Vec3(3, -6, 9)));
  EXPECT_TRUE(s.omega_body.isApprox(Vec3(4, -8, 12)));
  EXPECT_TRUE(s.specific_force_body.isApprox(Vec3(5, -10, 15)));
  // Halfway in attitude: half the angle about the same axis.
  const Eigen::AngleAxisd half(s.R_world_body);
  EXPECT_NEAR(half.angle(), 0.6, 1e-12);
  EXPECT_TRUE(half.axis().isApprox(Vec3(1, 2, 3).normalized(), 1e-12));
  EXPECT_TRUE(h.pose_at(1.25).R_world_body.isApprox(s.R_world_body));
}

TEST(StateHistory, ClampsOutsideItsSpan) {
  StateHistory h;
  h.append(state(0.0, Vec3(1, 1, 1), Eigen::Quaterniond::Identity()));
  EXPECT_TRUE(h.at(-3.0).p_world.isApprox(Vec3(1, 1, 1)));  // one sample: constant
  h.append(state(0.1, Vec3(2, 2, 2), Eigen::Quaterniond::Identity()));
  EXPECT_EQ(h.at(-1.0).p_world, Vec3(1, 1, 1));
  EXPECT_EQ(h.at(7.0).p_world, Vec3(2, 2, 2));
  EXPECT_EQ(h.at(7.0).t_s, 7.0);
}

TEST(StateHistory, DropsSamplesBeyondItsHorizon) {
  StateHistory h(0.5);
  for (int k = 0; k <= 1000; ++k)
    h.append(state(0.002 * k, Vec3(k, 0, 0), Eigen::Quaterniond::Identity()));
  EXPECT_TRUE(h.dropped());
  EXPECT_LE(h.size(), 252u);  // 0.5 s at 500 Hz, and the sample before
  EXPECT_LE(h.t_begin(), h.t_end() - 0.5);
  EXPECT_GT(h.t_begin(), h.t_end() - 0.5 - 0.002 - 1e-12);
  EXPECT_NEAR(h.at(h.t_end() - 0.5).p_world.x(), 750.0, 1e-6);
}

TEST(StateHistory, RejectsBadInput) {
  StateHistory h;
  EXPECT_THROW(h.at(0.0), std::invalid_argument);  // empty
  h.append(state(1.0, Vec3::Zero(), Eigen::Quaterniond::Identity()));
  EXPECT_THROW(h.append(state(0.5, Vec3::Zero(), Eigen::Quaterniond::Identity())),
               std::invalid_argument);  // time going backwards
  EXPECT_THROW(h.append(state(1.0, Vec3::Zero(), Eigen::Quaterniond::Identity())),
               std::invalid_argument);  // repeated
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(h.append(state(2.0, Vec3(nan, 0, 0), Eigen::Quaterniond::Identity())),
               std::invalid_argument);
  EXPECT_THROW(h.append(nan, Vec3::Zero(), Vec3::Zero(), Vec3::Zero(),
                        Eigen::Quaterniond::Identity(), Vec3::Zero(), Vec3::Zero()),
               std::invalid_argument);
  EXPECT_THROW(h.append(2.0, Vec3::Zero(), Vec3::Zero(), Vec3::Zero(),
                        Eigen::Quaterniond(0, 0, 0, 0), Vec3::Zero(), Vec3::Zero()),
               std::invalid_argument);
  EXPECT_THROW(StateHistory(0.0), std::invalid_argument);
}

TEST(StampClock, ClosedSpansHaveTheBatchStampsBitForBit) {
  for (const double t0 : {0.0, 0.37, -12.5, 1000.123}) {
    for (const double rate : {3.0, 20.0, 100.0, 7.3}) {
      for (const double length : {0.01, 0.5, 1.3, 61.7, 333.3}) {
        const StampClock clock(t0, t0 + length, rate, "test");
        const Eigen::Index n = Eigen::Index(std::ceil(length * rate - 1e-9));
        const VecX batch = VecX::LinSpaced(n, t0, t0 + double(n - 1) / rate);
        ASSERT_EQ(clock.count(), batch.size());
        for (Eigen::Index k = 0; k < n; ++k)
          ASSERT_EQ(clock.stamp(k), batch[k]) << t0 << " " << rate << " " << length << " " << k;
      }
    }
  }
  const StampClock open(2.0, std::numeric_limits<double>::infinity(), 20.0, "test");
  EXPECT_EQ(open.stamp(3), 2.0 + 3.0 / 20.0);
  EXPECT_THROW(StampClock(1.0, 1.0, 20.0, "test"), std::invalid_argument);
  EXPECT_THROW(StampClock(0.0, 1.0, 0.0, "test"), std::invalid_argument);
}

TEST(SensorSuite, PolledStepByStepEqualsTheBatchStreamsByteForByte) {
  const World room = dronument::testing::box_room(false);
  const Scene scene(room, {Walker{Vec3(4, 2, 0), Vec3(7, 4, 0), 1.0, 0.25, 1.75}}, Dust{0.05});
  const Trajectory tr = accelerating_turn();
  SensorSuiteParams params;
  params.depth.rate_hz = 10.0;      // several images within the span
  const double t0 = 0.0, t1 = 1.3;  // the last scan ends after t1
  const uint64_t seed = 3;

  SensorSuite suite(scene, params, seed, t0, t1);
  SensorMessages polled;
  for (int k = 0;; ++k) {
    const double t = std::min(0.002 * k, t1);
    append(polled, suite.poll(tr, t));
    if (t == t1) break;
  }
  EXPECT_EQ(suite.poll(tr, 1.5).lidar.stamp_s.size(), 0);  // nothing after the span

  const LidarScans lidar = simulate_lidar(tr, scene, params.lidar, t0, t1, seed * 8 + 1);
  const RangeReadings down =
      simulate_rangefinder(tr, scene, params.range_down, t0, t1, seed * 8 + 2);
  const RangeReadings up = simulate_rangefinder(tr, scene, params.range_up, t0, t1, seed * 8 + 3);
  const std::vector<ImuReadings> imus =
      simulate_imus(tr, params.imu, t0, t1, {seed * 8 + 4, seed * 8 + 5, seed * 8 + 6});
  const DepthImages depth = simulate_depth_camera(tr, scene, params.depth, t0, t1, seed * 8 + 7);

  ASSERT_EQ(lidar.stamp_s.size(), 26);
  EXPECT_TRUE(same_bytes(polled.lidar.stamp_s, lidar.stamp_s));
  EXPECT_TRUE(same_bytes(polled.lidar.range_m, lidar.range_m));
  EXPECT_TRUE(same_bytes(polled.range_down.stamp_s, down.stamp_s));
  EXPECT_TRUE(same_bytes(polled.range_down.range_m, down.range_m));
  EXPECT_TRUE(same_bytes(polled.range_up.stamp_s, up.stamp_s));
  EXPECT_TRUE(same_bytes(polled.range_up.range_m, up.range_m));
  ASSERT_EQ(polled.imu.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_TRUE(same_bytes(polled.imu[i].stamp_s, imus[i].stamp_s));
    EXPECT_TRUE(same_bytes(polled.imu[i].gyro_rps, imus[i].gyro_rps));
    EXPECT_TRUE(same_bytes(polled.imu[i].accel_mps2, imus[i].accel_mps2));
    EXPECT_TRUE(same_bytes(polled.imu[i].gyro_bias_rps, imus[i].gyro_bias_rps));
    EXPECT_TRUE(same_bytes(polled.imu[i].accel_bias_mps2, imus[i].accel_bias_mps2));
    EXPECT_EQ(polled.imu[i].R_body_imu, imus[i].R_body_imu);
  }
  ASSERT_EQ(depth.stamp_s.size(), 13);
  EXPECT_TRUE(same_bytes(polled.depth.stamp_s, depth.stamp_s));
  EXPECT_TRUE(same_bytes(polled.depth.depth_m, depth.depth_m));
}

TEST(SensorSuite, ScansArriveOnceTheirRevolutionHasEnded) {
  const World room = dronument::testing::box_room(false);
  const Scene scene(room);
  const Trajectory tr = accelerating_turn();
  SensorSuite suite(scene, SensorSuiteParams{}, 1);
  EXPECT_EQ(suite.poll(tr, 0.0).imu[0].stamp_s.size(), 1);  // the IMUs read at their stamps
  EXPECT_EQ(suite.poll(tr, 0.0499).lidar.stamp_s.size(), 0);
  const SensorMessages m = suite.poll(tr, 0.05);
  ASSERT_EQ(m.lidar.stamp_s.size(), 1);
  EXPECT_EQ(m.lidar.stamp_s[0], 0.0);
  EXPECT_EQ(m.range_down.stamp_s.size(), 1);  // 0.05 (0.00 ... 0.04 came before)
}

TEST(SensorSuite, HoveringDynamicsImuReadsGravityAlongBodyZ) {
  const World room = dronument::testing::box_room(false);
  const Scene scene(room);
  Multirotor vehicle;
  MultirotorState start;
  start.p_world = Vec3(5, 3, 1.5);
  start.rotor_speed_rad_s = vehicle.hover_command();
  vehicle.set_state(start);
  StateHistory history(1.0);
  const auto record = [&] {
    const MultirotorState& s = vehicle.state();
    const MultirotorOutputs o = vehicle.outputs();
    history.append(vehicle.time_s(), s.p_world, s.v_world, o.a_world_mps2, s.q_world_body,
                   s.omega_body, o.specific_force_body_mps2);
  };
  SensorSuiteParams params;
  params.imu.gyro_bias_initial = params.imu.accel_bias_initial = 0.0;
  params.imu.gyro_bias_walk = params.imu.accel_bias_walk = 0.0;
  params.imu.misalignment_rad = 0.0;
  params.imu.accel_noise_density = params.imu.gyro_noise_density = 0.0;
  SensorSuite suite(scene, params, 2);
  record();
  SensorMessages all;
  for (int k = 0; k < 1000; ++k) {  // 2 s at 500 Hz
    vehicle.step(0.002, vehicle.hover_command());
    record();
    append(all, suite.poll(history, vehicle.time_s()));
  }
  ASSERT_EQ(all.imu.size(), 3u);
  ASSERT_EQ(all.imu[0].stamp_s.size(), 201);
  const double g = vehicle.params().gravity_mps2;
  for (Eigen::Index k = 0; k < 201; ++k) {
    EXPECT_NEAR(all.imu[0].accel_mps2(k, 2), g, 1e-3);
    EXPECT_NEAR(all.imu[0].accel_mps2.row(k).head<2>().norm(), 0.0, 1e-3);
    EXPECT_NEAR(all.imu[0].gyro_rps.row(k).norm(), 0.0, 1e-6);
  }
  EXPECT_EQ(all.lidar.stamp_s.size(), 40);  // revolutions ended by 2 s: 0 ... 1.95
  EXPECT_LE(history.size(), 502u);          // the horizon bounds the memory
  EXPECT_NEAR(all.range_down.range_m.mean(), 1.5 - 0.08, 0.02);
}

TEST(SensorSuite, RejectsBadPolls) {
  const World room = dronument::testing::box_room(false);
  const Scene scene(room);
  StateHistory history(0.1);
  for (int k = 0; k <= 100; ++k)
    history.append(state(0.01 * k, Vec3(5, 3, 1.5), Eigen::Quaterniond::Identity()));
  SensorSuite suite(scene, SensorSuiteParams{}, 1);
  // The first scan needs t = 0, which the 0.1 s horizon has dropped.
  EXPECT_THROW(suite.poll(history, 1.0), std::invalid_argument);
  SensorSuite fresh(scene, SensorSuiteParams{}, 1, 0.95);
  fresh.poll(history, 0.97);
  EXPECT_THROW(fresh.poll(history, 0.96), std::invalid_argument);  // time going backwards
  EXPECT_THROW(fresh.poll(history, std::numeric_limits<double>::quiet_NaN()),
               std::invalid_argument);
  EXPECT_THROW(fresh.poll(history, 1.2), std::invalid_argument);  // beyond the last state
  SensorSuiteParams bad;
  bad.imu_count = -1;
  EXPECT_THROW(SensorSuite(scene, bad, 1), std::invalid_argument);
}
