// SPDX-License-Identifier: BSD-3-Clause
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <vector>

#include "dronument/loop/closed_loop.hpp"
#include "rooms.hpp"

namespace dronument {
namespace {

// The map frame is the world frame shifted by this (a translation, as a prepared map's).
const Vec3 kMapOrigin(1.0, -0.5, 0.2);

// An L-shaped pillar (world frame), so that the room is not symmetric.
const Vec3 kPillarA_lo(6.0, 3.8, 0.0), kPillarA_hi(6.6, 4.2, 4.0);
const Vec3 kPillarB_lo(6.2, 3.0, 0.0), kPillarB_hi(6.6, 3.8, 4.0);

World room_with_pillar() {
  World room = testing::box_room();
  std::vector<Primitive> p = room.primitives();
  p.push_back(Primitive::make_box(kPillarA_lo, kPillarA_hi, "pillar"));
  p.push_back(Primitive::make_box(kPillarB_lo, kPillarB_hi, "pillar"));
  return World(p, "room with a pillar");
}

bool in_box(const Vec3& q, const Vec3& lo, const Vec3& hi) {
  return (q.array() > lo.array()).all() && (q.array() < hi.array()).all();
}
bool solid_world(const Vec3& q) {
  const bool outside = q.x() < 0 || q.x() > 10 || q.y() < 0 || q.y() > 6 || q.z() < 0 || q.z() > 4;
  return outside || in_box(q, kPillarA_lo, kPillarA_hi) || in_box(q, kPillarB_lo, kPillarB_hi);
}

// The localizer's map of the same room, in the map frame: occupancy at 0.1 m and survey points
// on every inner face at 0.1 m.
OccupancyMap room_map() {
  OccupancyMap map(0.1);
  std::vector<Vec3> occupied, free;
  for (double x = -0.15; x <= 10.15; x += 0.1)
    for (double y = -0.15; y <= 6.15; y += 0.1)
      for (double z = -0.15; z <= 4.15; z += 0.1) {
        const Vec3 q(x, y, z);
        (solid_world(q) ? occupied : free).push_back(q - kMapOrigin);
      }
  map.insert_free(Eigen::Map<const Points>(free.data()->data(), Eigen::Index(free.size()), 3));
  map.insert_occupied(
      Eigen::Map<const Points>(occupied.data()->data(), Eigen::Index(occupied.size()), 3));
  return map;
}

Points room_points() {
  std::vector<Vec3> pts;
  for (double a = 0.05; a < 10.0; a += 0.1)
    for (double b = 0.05; b < 6.0; b += 0.1) pts.push_back({a, b, 0.0}), pts.push_back({a, b, 4.0});
  for (double a = 0.05; a < 10.0; a += 0.1)
    for (double z = 0.05; z < 4.0; z += 0.1) pts.push_back({a, 0.0, z}), pts.push_back({a, 6.0, z});
  for (double b = 0.05; b < 6.0; b += 0.1)
    for (double z = 0.05; z < 4.0; z += 0.1)
      pts.push_back({0.0, b, z}), pts.push_back({10.0, b, z});
  // The pillar's exposed faces.
  for (double z = 0.05; z < 4.0; z += 0.1) {
    for (double x = 6.05; x < 6.6; x += 0.1) pts.push_back({x, 4.2, z});
    for (double x = 6.05; x < 6.2; x += 0.1) pts.push_back({x, 3.8, z});
    for (double y = 3.85; y < 4.2; y += 0.1) pts.push_back({6.0, y, z});
    for (double y = 3.05; y < 3.8; y += 0.1) pts.push_back({6.2, y, z});
    for (double x = 6.25; x < 6.6; x += 0.1) pts.push_back({x, 3.0, z});
    for (double y = 3.05; y < 4.2; y += 0.1) pts.push_back({6.6, y, z});
  }
  Points out(Eigen::Index(pts.size()), 3);
  for (size_t i = 0; i < pts.size(); ++i)
    out.row(Eigen::Index(i)) = (pts[i] - kMapOrigin).transpose();
  return out;
}

// Rest-to-rest minimum-jerk moves through `waypoints` (map frame), `durations` each, yaw 0,
// sampled at 100 Hz: takeoff, hover, a leg, landing.
Trajectory min_jerk(const std::vector<Vec3>& waypoints, const std::vector<double>& durations) {
  std::vector<double> t;
  std::vector<Vec3> p, v, a;
  double t0 = 0.0;
  for (size_t k = 0; k + 1 < waypoints.size(); ++k) {
    const double T = durations[k];
    const Vec3 d = waypoints[k + 1] - waypoints[k];
    const int n = int(std::lround(T * 100.0));
    for (int i = (k == 0 ? 0 : 1); i <= n; ++i) {
      const double s = double(i) / n;
      const double pos = 10 * std::pow(s, 3) - 15 * std::pow(s, 4) + 6 * std::pow(s, 5);
      const double vel = (30 * s * s - 60 * std::pow(s, 3) + 30 * std::pow(s, 4)) / T;
      const double acc = (60 * s - 180 * s * s + 120 * std::pow(s, 3)) / (T * T);
      t.push_back(t0 + s * T);
      p.push_back(waypoints[k] + pos * d);
      v.push_back(vel * d);
      a.push_back(acc * d);
    }
    t0 += T;
  }
  const Eigen::Index n = Eigen::Index(t.size());
  VecX ts(n), yaw = VecX::Zero(n);
  Points P(n, 3), V(n, 3), A(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    ts[i] = t[size_t(i)];
    P.row(i) = p[size_t(i)].transpose();
    V.row(i) = v[size_t(i)].transpose();
    A.row(i) = a[size_t(i)].transpose();
  }
  return Trajectory(ts, P, V, A, yaw);
}

struct Room {
  World world = room_with_pillar();
  OccupancyMap map = room_map();
  Points points = room_points();
  ClosedLoopParams params;
  Room() {
    params.map_origin_world_m = kMapOrigin;
    params.floor_height_world_m = 0.0;
    params.sensors.depth.rate_hz = 0.0;  // the localizer does not use it
  }
  // Takeoff from (3, 2) to 1.5 m, hover, 2 m along +x, hover, a slow landing below the floor (the
  // reference keeps descending until touchdown).
  Trajectory flight(double hover_s = 2.0) const {
    const double rest = params.vehicle.rest_height_m;
    const Vec3 o = -kMapOrigin;
    const Vec3 a = o + Vec3(3.0, 2.0, rest), b = o + Vec3(3.0, 2.0, 1.5),
               c = o + Vec3(5.0, 2.0, 1.5), d = o + Vec3(5.0, 2.0, 0.5),
               e = o + Vec3(5.0, 2.0, rest - 0.3);
    return min_jerk({a, b, b, c, c, d, e}, {3.0, hover_s, 4.0, 1.0, 2.5, 4.0});
  }
  ClosedLoop loop(const Trajectory& desired, uint64_t seed = 7) const {
    return ClosedLoop(world, {}, Dust{}, map, points, desired, params, seed);
  }
};

// RMS position error of the records whose desired pose is above the floor's resting height
// (the landing reference presses on through the floor until touchdown).
double rmse(const std::vector<ClosedLoopRecord>& r, bool fused, double rest_z_map) {
  double sum = 0.0;
  int n = 0;
  for (const ClosedLoopRecord& x : r)
    if (x.p_des_map.z() > rest_z_map)
      sum += ((fused ? x.p_est_map : x.p_des_map) - x.p_true_map).squaredNorm(), ++n;
  return std::sqrt(sum / n);
}

// Every recorded value as bytes.
std::vector<unsigned char> bytes_of(const std::vector<ClosedLoopRecord>& records) {
  std::vector<double> v;
  for (const ClosedLoopRecord& r : records) {
    v.push_back(r.t_s);
    for (const Vec3* q :
         {&r.p_true_map, &r.v_true, &r.p_est_map, &r.v_est, &r.p_des_map, &r.p_ref_map})
      v.insert(v.end(), q->data(), q->data() + 3);
    v.insert(v.end(), {r.yaw_true_rad, r.yaw_est_rad, r.yaw_des_rad, r.yaw_ref_rad,
                       double(r.control_status), double(r.fused_status),
                       double(r.tilt_limited + 2 * r.thrust_limited + 4 * r.mixer_saturated)});
    v.insert(v.end(), r.rotor_speed_cmd_rad_s.data(), r.rotor_speed_cmd_rad_s.data() + kMaxRotors);
    v.insert(v.end(), r.rotor_speed_rad_s.data(), r.rotor_speed_rad_s.data() + kMaxRotors);
    v.insert(v.end(), {r.thrust_cmd_n, r.tilt_des_rad, double(r.tracker_iterations)});
  }
  std::vector<unsigned char> b(v.size() * sizeof(double));
  std::memcpy(b.data(), v.data(), b.size());
  return b;
}

TEST(ClosedLoop, FliesTakeoffHoverLegAndLandingOnTheLocalization) {
  const Room room;
  const Trajectory desired = room.flight();
  ClosedLoop loop = room.loop(desired);
  loop.run_until(desired.t_end() + 5.0);  // the reference holds its end, below the floor
  ASSERT_FALSE(loop.collision()) << loop.collision()->label;
  // Touchdown detected after the reference has reached the floor: the flight ends there.
  ASSERT_EQ(loop.end(), FlightEnd::kTouchdown);
  EXPECT_GT(loop.touchdown_t_s(), desired.t_end() - 1.5);
  EXPECT_LT(loop.touchdown_t_s(), desired.t_end() + 4.0);
  EXPECT_FALSE(loop.step());
  const auto& r = loop.records();
  EXPECT_NEAR(r.back().t_s, loop.touchdown_t_s(), 1e-9);
  EXPECT_EQ(r.back().phase, FlightPhase::kLanded);
  EXPECT_EQ(r.back().fused_status, FusedStatus::kLocal);
  for (const ClosedLoopRecord& x : r) {
    EXPECT_TRUE(x.estimate_valid);
    EXPECT_NE(x.control_status, ControlStatus::kInvalidInput);
  }
  const double rest_z_map = room.params.vehicle.rest_height_m - kMapOrigin.z();
  const double tracking = rmse(r, false, rest_z_map), fused = rmse(r, true, rest_z_map);
  RecordProperty("tracking_rmse_m", std::to_string(tracking));
  RecordProperty("fused_rmse_m", std::to_string(fused));
  std::printf(
      "tracking RMSE %.4f m, fused RMSE %.4f m, touchdown at %.2f s (reference at the "
      "floor %.2f s)\n",
      tracking, fused, loop.touchdown_t_s(), desired.t_end());
  EXPECT_LT(tracking, 0.05);
  EXPECT_LT(fused, 0.035);
  // Landed: at rest on the floor near the leg's end, motors stopped.
  EXPECT_TRUE(loop.vehicle().on_floor());
  EXPECT_NEAR(loop.vehicle().state().p_world.x(), 5.0, 0.15);
}

// The MPC's horizon, statuses and smooth reference are recorded at every control period.
TEST(ClosedLoop, RecordsTheMpcHorizonAndItsStatus) {
  const Room room;
  const Trajectory desired = room.flight(6.0);
  ClosedLoop loop = room.loop(desired);
  loop.run_until(8.0);
  const auto& r = loop.records();
  ASSERT_EQ(loop.horizons().size(), r.size());
  for (size_t k = 0; k < r.size(); ++k) {
    const HorizonSamples& h = loop.horizons()[k];
    ASSERT_EQ(h.rows(), room.params.tracker.horizon_steps);
    for (QpStatus s : r[k].tracker_status)
      EXPECT_TRUE(s == QpStatus::solved || s == QpStatus::softened);
    // The first predicted sample is one control period ahead: where the reference is.
    EXPECT_LT((h.row(0).head<3>().transpose() - r[k].p_ref_map).norm(), 1e-9);
    // The MPC's reference respects its limits (1 % solver tolerance on snap).
    EXPECT_LE(r[k].v_ref.cwiseAbs().maxCoeff(), 1.0 + 1e-6);
  }
  // Over a 6 s hover (3-9 s) the MPC's reference settles on the desired pose: the virtual
  // vehicle overshoots the takeoff by ~2 cm and returns slowly (measured 1.8 cm at 4.5 s, 1.0 cm
  // at 7 s: the first 10 ms input is the plan's flattest direction).
  double early = 0.0, late = 0.0;
  for (const ClosedLoopRecord& x : r) {
    if (std::abs(x.t_s - 4.5) < 0.005) early = (x.p_ref_map - x.p_des_map).norm();
    if (std::abs(x.t_s - 7.0) < 0.005) late = (x.p_ref_map - x.p_des_map).norm();
  }
  EXPECT_LT(early, 0.03);
  EXPECT_LT(late, 0.7 * early);
}

TEST(ClosedLoop, TheDirectStageHandsTheDesiredTrajectoryThrough) {
  Room room;
  room.params.reference_stage = ReferenceStage::kDirect;
  const Trajectory desired = room.flight();
  ClosedLoop loop = room.loop(desired);
  loop.run_until(6.0);
  ASSERT_FALSE(loop.collision());
  for (const ClosedLoopRecord& x : loop.records()) {
    EXPECT_LT((x.p_ref_map - x.p_des_map).norm(), 1e-12);
    EXPECT_EQ(x.tracker_iterations, 0);
  }
  EXPECT_EQ(loop.horizons().front().rows(), 0);
}

// On the floor before takeoff the motors idle: the floor carries the weight and friction holds
// the vehicle in a 3 m/s wind; the controllers start when the desired trajectory rises.
TEST(ClosedLoop, WaitsOnTheFloorWithIdleMotorsUntilTheTakeoff) {
  Room room;
  room.params.wind.mean_world_mps = Vec3(3.0, 0.0, 0.0);
  const double rest = room.params.vehicle.rest_height_m;
  const Vec3 o = -kMapOrigin;
  const Vec3 a = o + Vec3(3.0, 2.0, rest - 0.05), b = o + Vec3(3.0, 2.0, 1.5);
  const Trajectory desired = min_jerk({a, a, b}, {2.0, 3.0});
  ClosedLoop loop = room.loop(desired);
  loop.run_until(1.9);
  EXPECT_EQ(loop.phase(), FlightPhase::kGrounded);
  for (const ClosedLoopRecord& r : loop.records()) {
    EXPECT_EQ(r.phase, FlightPhase::kGrounded);
    EXPECT_DOUBLE_EQ(r.rotor_speed_cmd_rad_s[0], room.params.vehicle.min_rotor_speed_rad_s);
    EXPECT_LT((r.p_true_map - a).head<2>().norm(), 1e-3);
  }
  loop.run_until(5.0);
  EXPECT_EQ(loop.phase(), FlightPhase::kFlying);
  EXPECT_FALSE(loop.collision());
  // Thrust-limited in the wind, the climb lags the desired 1.5 m by about 0.3 m; where within
  // centimetres moves with the estimate's noise (1.199-1.218 m measured with equally good fixes).
  EXPECT_GT(loop.records().back().p_true_map.z(), 1.15);
}

// A 2 m circle at 2.5 m/s with perfect state: the MPC (limits raised for it) and the SO(3)
// controller track it within centimetres; the MPC's virtual vehicle, started at rest without the
// circle's centripetal acceleration, settles on the circle within millimetres after 12 s.
TEST(MpcReference, TracksAFastCircleWithPerfectState) {
  const double r = 2.0, w = 2.5 / r, dt = 0.002;
  std::vector<double> t;
  std::vector<Vec3> p, v, a;
  for (int k = 0; k <= 3000; ++k) {
    const double s = k * 0.01;
    t.push_back(s);
    p.emplace_back(r * std::cos(w * s), r * std::sin(w * s), 2.0);
    v.emplace_back(-r * w * std::sin(w * s), r * w * std::cos(w * s), 0.0);
    a.emplace_back(-r * w * w * std::cos(w * s), -r * w * w * std::sin(w * s), 0.0);
  }
  const Eigen::Index n = Eigen::Index(t.size());
  VecX ts(n), yaw = VecX::Zero(n);
  Points P(n, 3), V(n, 3), A(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    ts[i] = t[size_t(i)];
    P.row(i) = p[size_t(i)].transpose();
    V.row(i) = v[size_t(i)].transpose();
    A.row(i) = a[size_t(i)].transpose();
  }
  const Trajectory circle(ts, P, V, A, yaw);
  TrackerParams tracker;
  tracker.horizontal = AxisLimits{3.0, 4.0, 20.0, 20.0};
  MpcReference stage(circle, tracker);
  MultirotorParams vehicle;
  FlightControl control(So3ControllerParams{}, RateControllerParams{}, vehicle, 5);
  MultirotorState start;
  start.p_world = p[0];
  start.v_world = v[0];
  start.rotor_speed_rad_s =
      RotorVector::Constant(vehicle.rotor_count, hover_rotor_speed_rad_s(vehicle));
  Points refs;
  const long steps = 10000;  // 20 s
  const Points flown =
      fly_tracked_with_perfect_state(vehicle, control, stage, start, 0.0, steps, dt, 5, &refs);
  double sum = 0.0, ref_sum = 0.0;
  int count = 0;
  for (long k = 2500; k < steps; ++k) {  // after 5 s
    Vec3 pd, vd, ad;
    double y;
    circle.interpolate((k + 1) * dt, pd, vd, ad, y);
    sum += (flown.row(k).transpose() - pd).squaredNorm();
    ++count;
    if (k < 6000) continue;
    circle.interpolate((k / 5) * 5 * dt + 0.01, pd, vd, ad, y);  // the reference's time
    ref_sum += (refs.row(k).transpose() - pd).squaredNorm();
  }
  const double rmse = std::sqrt(sum / count), ref_rmse = std::sqrt(ref_sum / (steps - 6000));
  std::printf("circle: tracking RMSE %.4f m, MPC reference RMSE %.4f m\n", rmse, ref_rmse);
  EXPECT_LT(rmse, 0.06);
  EXPECT_LT(ref_rmse, 0.006);
}

TEST(ClosedLoop, SameSeedGivesIdenticalRecords) {
  const Room room;
  const Trajectory desired = room.flight();
  ClosedLoop a = room.loop(desired, 3), b = room.loop(desired, 3), c = room.loop(desired, 4);
  for (ClosedLoop* l : {&a, &b, &c}) l->run_until(4.0);
  EXPECT_EQ(bytes_of(a.records()), bytes_of(b.records()));
  EXPECT_NE(bytes_of(a.records()), bytes_of(c.records()));
}

// The controllers fly the estimate, not the truth: an estimate 0.3 m too far along +x puts the
// vehicle 0.3 m short of the reference.
TEST(ClosedLoop, AnEstimateOffsetShowsInTheFlownPath) {
  const Room room;
  const Trajectory desired = room.flight(6.0);
  ClosedLoop loop = room.loop(desired);
  loop.set_estimate_fault([](double t_s, StateEstimate& e) {
    if (t_s >= 3.0) e.p_world.x() += 0.3;
  });
  loop.run_until(8.0);
  ASSERT_FALSE(loop.collision());
  double dx = 0.0;
  int n = 0;
  for (const ClosedLoopRecord& r : loop.records())
    if (r.t_s >= 6.0) dx += r.p_true_map.x() - r.p_des_map.x(), ++n;
  EXPECT_NEAR(dx / n, -0.3, 0.05);
}

// Without the supervisor, the controller's own guard: a NaN estimate gives its safe command.
TEST(ClosedLoop, ANanEstimateGivesInvalidInputAndAFiniteCommand) {
  Room room;
  room.params.supervise = false;
  const Trajectory desired = room.flight();
  ClosedLoop loop = room.loop(desired);
  loop.set_estimate_fault([](double t_s, StateEstimate& e) {
    if (t_s >= 2.995 && t_s < 3.045) e.v_world.y() = std::nan("");
  });
  loop.run_until(3.5);
  int invalid = 0;
  for (const ClosedLoopRecord& r : loop.records()) {
    EXPECT_TRUE(r.rotor_speed_cmd_rad_s.head(4).allFinite());
    const bool bad = r.t_s >= 2.995 && r.t_s < 3.045;
    EXPECT_EQ(!r.estimate_valid, bad) << r.t_s;
    if (bad) {
      EXPECT_EQ(r.control_status, ControlStatus::kInvalidInput);
    }
    invalid += r.control_status == ControlStatus::kInvalidInput;
  }
  EXPECT_EQ(invalid, 5);
  EXPECT_FALSE(loop.collision());
}

TEST(ClosedLoop, ACollisionEndsTheFlightAndIsRecorded) {
  Room room;
  room.params.supervise = false;  // the supervisor would hold before the pillar
  const double rest = room.params.vehicle.rest_height_m;
  const Vec3 o = -kMapOrigin;
  // Straight through the pillar at 1.5 m.
  const Trajectory desired = min_jerk(
      {o + Vec3(3.0, 4.0, rest), o + Vec3(3.0, 4.0, 1.5), o + Vec3(8.5, 4.0, 1.5)}, {3.0, 4.0});
  ClosedLoop loop = room.loop(desired);
  loop.run_until(desired.t_end());
  ASSERT_TRUE(loop.collision());
  EXPECT_EQ(loop.collision()->label, "pillar");
  EXPECT_FALSE(loop.step());
  EXPECT_LT(loop.t_s(), desired.t_end());
}

// The supervisor in the loop: a nominal flight raises nothing above a warning.
TEST(ClosedLoopSafety, ANominalFlightRaisesNoReaction) {
  const Room room;
  const Trajectory desired = room.flight();
  ClosedLoop loop = room.loop(desired);
  loop.run_until(desired.t_end() + 5.0);
  ASSERT_EQ(loop.end(), FlightEnd::kTouchdown);
  for (const ClosedLoopRecord& r : loop.records()) {
    EXPECT_LE(r.safety_action, SafetyAction::kWarn) << r.t_s;
  }
  EXPECT_LT(loop.battery().state_of_charge, 1.0);
  EXPECT_GT(loop.battery().state_of_charge, 0.9);
}

// The operator orders a landing in the hover: the vehicle lands where it is.
TEST(ClosedLoopSafety, AnOperatorLandingLandsInPlace) {
  const Room room;
  const Trajectory desired = room.flight(6.0);
  ClosedLoop loop = room.loop(desired);
  loop.run_until(5.0);
  const Vec3 here = loop.estimate_map().p_world;
  loop.command(OperatorCommand::kLand);
  loop.run_until(20.0);
  EXPECT_EQ(loop.reaction(), SafetyAction::kLand);
  ASSERT_EQ(loop.end(), FlightEnd::kTouchdown);
  const Vec3 landed = loop.vehicle().state().p_world - kMapOrigin;
  EXPECT_LT((landed - here).head<2>().norm(), 0.3);
  EXPECT_FALSE(loop.collision());
}

// A NaN estimate for 0.2 s in flight: the estimate counts as missing, the supervisor orders a
// failsafe landing, flown level without position feedback down to the floor, then disarms.
TEST(ClosedLoopSafety, ANanEstimateGivesAFailsafeLanding) {
  const Room room;
  const Trajectory desired = room.flight(6.0);
  ClosedLoop loop = room.loop(desired);
  loop.set_estimate_fault([](double t_s, StateEstimate& e) {
    if (t_s >= 5.0 && t_s < 5.2) e.p_world.x() = std::nan("");
  });
  loop.run_until(5.02);
  EXPECT_EQ(loop.reaction(), SafetyAction::kFailsafeLand);  // within two control periods
  loop.run_until(30.0);
  EXPECT_FALSE(loop.collision());
  EXPECT_TRUE(loop.end() == FlightEnd::kTouchdown || loop.end() == FlightEnd::kDisarmed);
  EXPECT_TRUE(loop.vehicle().on_floor());
  for (const ClosedLoopRecord& r : loop.records()) {
    EXPECT_TRUE(r.rotor_speed_cmd_rad_s.head(4).allFinite());
  }
}

// The operator link is cut: hold, then 5 s later a return along the way flown and a landing at
// the takeoff point.
TEST(ClosedLoopSafety, ALostOperatorLinkHoldsThenReturnsHome) {
  const Room room;
  const Trajectory desired = room.flight(2.0);
  ClosedLoop loop = room.loop(desired);
  loop.run_until(8.0);  // along the leg
  loop.set_operator_link(false);
  loop.run_until(9.5);
  EXPECT_EQ(loop.reaction(), SafetyAction::kHold);
  loop.run_until(60.0);
  EXPECT_EQ(loop.reaction(), SafetyAction::kReturnToTakeoff);
  ASSERT_EQ(loop.end(), FlightEnd::kTouchdown);
  const Vec3 landed = loop.vehicle().state().p_world;
  EXPECT_LT((landed - Vec3(3.0, 2.0, 0.0)).head<2>().norm(), 0.3);
  EXPECT_FALSE(loop.collision());
}

// The lidar goes silent in the hover: its timeout (0.3 s) orders a landing, flown on the
// inertial and rangefinder estimate, in place.
TEST(ClosedLoopSafety, ALostLidarLandsInPlace) {
  const Room room;
  const Trajectory desired = room.flight(6.0);
  ClosedLoop loop = room.loop(desired);
  loop.set_message_fault([](double t_s, SensorMessages& m) {
    if (t_s >= 5.0) m.lidar.stamp_s.resize(0), m.lidar.range_m.resize(0, m.lidar.range_m.cols());
  });
  loop.run_until(5.45);
  EXPECT_EQ(loop.reaction(), SafetyAction::kLand);
  const Vec3 here = loop.vehicle().state().p_world;
  loop.run_until(30.0);
  EXPECT_FALSE(loop.collision());
  // Down: the touchdown detected, or the supervisor's disarm on the floor (without scans the
  // estimate drifts and the attitude error there grows past its limit).
  EXPECT_TRUE(loop.end() == FlightEnd::kTouchdown || loop.end() == FlightEnd::kDisarmed);
  EXPECT_TRUE(loop.vehicle().on_floor());
  EXPECT_LT((loop.vehicle().state().p_world - here).head<2>().norm(), 0.3);
}

// The operator terminates the trajectory mid-leg: the vehicle stops where it is and hovers.
TEST(ClosedLoopSafety, ATerminatedTrajectoryHoversWhereTheVehicleStops) {
  const Room room;
  const Trajectory desired = room.flight(2.0);
  ClosedLoop loop = room.loop(desired);
  loop.run_until(6.5);  // along the leg from (3, 2) to (5, 2)
  const Vec3 here = loop.estimate_map().p_world;
  loop.command(OperatorCommand::kTerminateTrajectory);
  loop.run_until(12.0);
  EXPECT_EQ(loop.reaction(), SafetyAction::kTerminateTrajectory);
  EXPECT_EQ(loop.safety_status().state, SafetyState::kTrajectoryTerminated);
  const Vec3 p = loop.vehicle().state().p_world - kMapOrigin;
  EXPECT_LT((p - here).norm(), 0.4);             // stopped near where it was
  EXPECT_LT(p.x(), 5.0 - kMapOrigin.x() - 0.3);  // not at the leg's end
  EXPECT_LT(loop.vehicle().state().v_world.norm(), 0.1);
  EXPECT_FALSE(loop.collision());
}

// A hold resumed in the autonomous mode (nothing demands the hold any more): the rest of the
// mission is flown from where it was left, later by the hold's length, to its touchdown.
TEST(ClosedLoopSafety, AHoldResumedFliesTheRestOfTheMission) {
  const Room room;
  const Trajectory desired = room.flight(2.0);
  ClosedLoop loop = room.loop(desired);
  loop.run_until(6.5);  // along the leg from (3, 2) to (5, 2)
  const Vec3 here = loop.estimate_map().p_world;
  loop.command(OperatorCommand::kHold);
  loop.run_until(9.5);
  ASSERT_EQ(loop.reaction(), SafetyAction::kHold);
  EXPECT_LT((loop.vehicle().state().p_world - kMapOrigin - here).norm(), 0.4);
  loop.command(OperatorCommand::kAutonomous);
  loop.run_until(9.6);
  EXPECT_EQ(loop.reaction(), SafetyAction::kNone);
  EXPECT_EQ(loop.safety_status().state, SafetyState::kNominal);
  double x_max = -1e9;
  while (loop.t_s() < desired.t_end() + 3.0 + 5.0 && loop.end() == FlightEnd::kFlying) {
    loop.run_until(loop.t_s() + 0.1);
    x_max = std::max(x_max, loop.vehicle().state().p_world.x());
  }
  EXPECT_EQ(loop.end(), FlightEnd::kTouchdown);
  EXPECT_GT(x_max, 5.0 - 0.1);  // the leg's end reached after the resume
  EXPECT_FALSE(loop.collision());
}

// Disarm is final: the motors stop at once (the vehicle drops), nothing restarts them.
TEST(ClosedLoopSafety, ADisarmStopsTheMotorsForGood) {
  const Room room;
  const Trajectory desired = room.flight(6.0);
  ClosedLoop loop = room.loop(desired);
  loop.run_until(5.0);
  loop.command(OperatorCommand::kDisarm);
  loop.run_until(5.02);
  EXPECT_EQ(loop.reaction(), SafetyAction::kDisarm);
  loop.command(OperatorCommand::kTakeover);  // refused: disarmed is final
  loop.run_until(10.0);
  EXPECT_EQ(loop.safety_status().state, SafetyState::kDisarmed);
  EXPECT_NE(loop.end(), FlightEnd::kFlying);
  EXPECT_TRUE(loop.vehicle().on_floor() || loop.collision());
  const ClosedLoopRecord& last = loop.records().back();
  EXPECT_EQ(last.rotor_speed_cmd_rad_s.head(4).norm(), 0.0);
}

// ---- Fault drills ----

TEST(FaultDrills, AreValidatedAndNamed) {
  FaultDrill f;
  EXPECT_NO_THROW(validate(f));
  f.duration_s = 0.0;
  EXPECT_THROW(validate(f), std::invalid_argument);
  f = FaultDrill{};
  f.kind = FaultKind::kEstimateDrift;
  EXPECT_THROW(validate(f), std::invalid_argument);  // no size
  f.size = 0.1;
  f.direction = Vec3::Zero();
  EXPECT_THROW(validate(f), std::invalid_argument);
  f = FaultDrill{};
  f.kind = FaultKind::kMotorLoss;
  f.size = 1.5;
  EXPECT_THROW(validate(f), std::invalid_argument);
  f = FaultDrill{};
  f.kind = FaultKind::kStreamBlank;
  f.stream = SensorStream::kImu;
  EXPECT_THROW(validate(f), std::invalid_argument);
  EXPECT_STREQ(name(FaultKind::kReferenceRunaway), "reference_runaway");
  EXPECT_STREQ(name(SensorStream::kRangeDown), "range_down");
}

SensorMessages one_of_each(double t_s, float value) {
  SensorMessages m;
  m.lidar.stamp_s = VecX::Constant(1, t_s);
  m.lidar.range_m = FloatRows::Constant(1, 4, value);
  m.range_down.stamp_s = VecX::Constant(1, t_s);
  m.range_down.range_m = VecX::Constant(1, value);
  m.imu.resize(2);
  for (ImuReadings& r : m.imu) {
    r.stamp_s = VecX::Constant(1, t_s);
    r.gyro_rps = Points::Constant(1, 3, value);
    r.accel_mps2 = Points::Constant(1, 3, value);
  }
  return m;
}

// A freeze repeats the last healthy message's values with new stamps, a blank sends NaN, a
// loss sends nothing; outside the fault's span the messages pass untouched.
TEST(FaultDrills, StreamFaultsAlterOnlyTheirStreamAndSpan) {
  std::vector<FaultDrill> faults(3);
  faults[0].kind = FaultKind::kStreamFreeze, faults[0].stream = SensorStream::kLidar;
  faults[1].kind = FaultKind::kStreamBlank, faults[1].stream = SensorStream::kRangeDown;
  faults[2].kind = FaultKind::kStreamLoss, faults[2].stream = SensorStream::kImu;
  for (FaultDrill& f : faults) f.onset_s = 1.0, f.duration_s = 1.0;
  StreamFaults streams;
  SensorMessages m = one_of_each(0.5, 3.0f);
  streams.apply(faults, 0.5, m);
  EXPECT_EQ(m.lidar.range_m(0, 2), 3.0f);  // before the onset: untouched
  m = one_of_each(1.5, 7.0f);
  streams.apply(faults, 1.5, m);
  EXPECT_EQ(m.lidar.stamp_s[0], 1.5);
  EXPECT_EQ(m.lidar.range_m(0, 2), 3.0f);  // frozen at the last healthy scan
  EXPECT_TRUE(std::isnan(m.range_down.range_m[0]));
  EXPECT_EQ(m.imu[0].stamp_s.size(), 0);
  EXPECT_EQ(m.imu[1].stamp_s.size(), 0);
  // A rate drop keeps a share of the messages, spread evenly.
  std::vector<FaultDrill> drop(1);
  drop[0].kind = FaultKind::kStreamRateDrop, drop[0].stream = SensorStream::kRangeDown;
  drop[0].size = 0.25;
  StreamFaults dropping;
  int kept = 0;
  for (int k = 0; k < 40; ++k) {
    SensorMessages one = one_of_each(0.01 * k, 1.0f);
    dropping.apply(drop, 0.01 * k, one);
    kept += int(one.range_down.stamp_s.size());
    EXPECT_EQ(one.lidar.stamp_s.size(), 1);
  }
  EXPECT_EQ(kept, 10);
  m = one_of_each(2.5, 9.0f);
  streams.apply(faults, 2.5, m);
  EXPECT_EQ(m.lidar.range_m(0, 2), 9.0f);
  EXPECT_EQ(m.range_down.range_m[0], 9.0);
  EXPECT_EQ(m.imu[0].stamp_s.size(), 1);
}

// A lidar delivering a fifth of its scans (4 Hz, gaps within the timeout): the rate measured
// over the last second falls below the floor (5 Hz), a warning, no reaction.
TEST(ClosedLoopSafety, ALidarRateDropWarns) {
  const Room room;
  ClosedLoop loop = room.loop(room.flight(6.0));
  FaultDrill f;
  f.kind = FaultKind::kStreamRateDrop;
  f.onset_s = 5.0;
  f.size = 0.2;
  loop.add_fault(f);
  loop.run_until(4.9);
  EXPECT_EQ(loop.safety_status().action, SafetyAction::kNone);
  loop.run_until(7.0);
  bool rate = false;
  for (const ClosedLoopRecord& r : loop.records())
    rate |= (r.safety_checks >> int(SafetyCheck::kSensorRate)) & 1u;
  EXPECT_TRUE(rate);
  EXPECT_EQ(loop.reaction(), SafetyAction::kNone);
  EXPECT_EQ(loop.safety_status().action, SafetyAction::kWarn);
}

// Frozen scans (the last one repeated, no-return beams included) are seen at the first repeat:
// a landing in place.
TEST(ClosedLoopSafety, AFrozenLidarLandsInPlace) {
  const Room room;
  const Trajectory desired = room.flight(6.0);
  ClosedLoop loop = room.loop(desired);
  FaultDrill f;
  f.kind = FaultKind::kStreamFreeze;
  f.onset_s = 5.0;
  loop.add_fault(f);
  loop.run_until(5.0 + 2.0 / room.params.sensors.lidar.rate_hz + 0.02);
  EXPECT_EQ(loop.reaction(), SafetyAction::kLand);
  const Vec3 here = loop.vehicle().state().p_world;
  loop.run_until(30.0);
  EXPECT_FALSE(loop.collision());
  EXPECT_TRUE(loop.vehicle().on_floor());
  EXPECT_LT((loop.vehicle().state().p_world - here).head<2>().norm(), 0.3);
}

// A reference that runs off towards the pillar: the path ahead (the MPC's horizon) meets the
// pillar in the map, the supervisor holds where the vehicle is, and it stops short of it.
TEST(ClosedLoopSafety, ARunawayReferenceIsHeldShortOfThePillar) {
  const Room room;
  const Trajectory desired = room.flight(6.0);
  ClosedLoop loop = room.loop(desired);
  FaultDrill f;
  f.kind = FaultKind::kReferenceRunaway;
  f.onset_s = 14.0;  // hovering at (5, 2, 1.5)
  f.size = 1.0;
  f.direction = Vec3(1.3, 1.6, 0.0);
  loop.add_fault(f);
  loop.run_until(25.0);
  EXPECT_EQ(loop.reaction(), SafetyAction::kHold);
  EXPECT_FALSE(loop.collision());
  bool obstacle = false;
  for (const ClosedLoopRecord& r : loop.records())
    obstacle |= (r.safety_checks >> int(SafetyCheck::kObstacle)) & 1u;
  EXPECT_TRUE(obstacle);
  const Vec3 p = loop.vehicle().state().p_world;
  EXPECT_LT(p.y(), 3.0 - room.params.vehicle.guard_radius_m - 0.3);  // well short of the face
  EXPECT_LT(loop.vehicle().state().v_world.norm(), 0.1);             // and stands
}

// A screen stands in the leg that the map does not know: the depth camera sees it on the
// path ahead and the supervisor holds short of it (without the supervisor the leg hits it).
TEST(ClosedLoopSafety, AnUnmappedObstacleSeenByTheDepthCameraIsHeldShortOf) {
  const Room room;
  std::vector<Primitive> p = room.world.primitives();
  const Vec3 lo(4.0, 1.6, 0.0), hi(4.3, 2.4, 3.0);
  p.push_back(Primitive::make_box(lo, hi, "screen"));
  const World cluttered(p, "room with a screen");
  const Trajectory desired = room.flight(2.0);
  ClosedLoopParams seeing = room.params;
  seeing.sensors.depth.rate_hz = 3.0;  // the front depth camera at its default rate
  // Every seed: the screen fills the lidar's front sector, MCL loses the fit, and the room
  // turned half round (the pillar where the screen is) is a twin of the place; the localizer
  // keeps the pose its ICP holds (20 of 20 seeds measured, worst error 0.11 m).
  for (uint64_t seed = 0; seed < 8; ++seed) {
    ClosedLoop loop(cluttered, {}, Dust{}, room.map, room.points, desired, seeing, seed);
    loop.run_until(12.0);
    EXPECT_FALSE(loop.collision()) << "seed " << seed;
    EXPECT_EQ(loop.reaction(), SafetyAction::kHold) << "seed " << seed;
    const Vec3 at = loop.vehicle().state().p_world;
    EXPECT_LT(at.x(), lo.x() - room.params.vehicle.guard_radius_m) << "seed " << seed;
    double worst_m = 0.0;
    for (const ClosedLoopRecord& r : loop.records())
      worst_m = std::max(worst_m, (r.p_est_map - r.p_true_map).norm());
    EXPECT_LT(worst_m, 0.3) << "seed " << seed;
  }
  ClosedLoopParams blind = seeing;
  blind.supervise = false;
  ClosedLoop unguarded(cluttered, {}, Dust{}, room.map, room.points, desired, blind, 7);
  unguarded.run_until(12.0);
  ASSERT_TRUE(unguarded.collision());
  EXPECT_EQ(unguarded.collision()->label, "screen");
}

// The estimate jumps 4.5 m towards a wall (a false relocalization): the ICP fixes and MCL
// disagree with it, and it stands outside the map's free space; a failsafe landing follows.
TEST(ClosedLoopSafety, AnEstimateJumpOutOfTheFreeSpaceIsCaught) {
  const Room room;
  ClosedLoop loop = room.loop(room.flight(6.0));
  FaultDrill f;
  f.kind = FaultKind::kEstimateJump;
  f.onset_s = 6.0;  // hovering at (3, 2, 1.5)
  f.size = 4.5;
  f.direction = Vec3::UnitY();
  loop.add_fault(f);
  loop.run_until(6.05);
  EXPECT_EQ(loop.reaction(), SafetyAction::kFailsafeLand);
  uint32_t seen = 0;
  for (const ClosedLoopRecord& r : loop.records()) seen |= r.safety_checks;
  for (SafetyCheck c : {SafetyCheck::kSafetyArea, SafetyCheck::kInnovation,
                        SafetyCheck::kDisagreement, SafetyCheck::kPositionError})
    EXPECT_TRUE((seen >> int(c)) & 1u) << name(c);
}

// A damaged cell: the voltage sags below the healthy model's at once, a landing follows.
TEST(ClosedLoopSafety, ABatterySagLands) {
  const Room room;
  ClosedLoop loop = room.loop(room.flight(6.0));
  FaultDrill f;
  f.kind = FaultKind::kBatterySag;
  f.onset_s = 5.0;
  f.size = 0.1;
  loop.add_fault(f);
  loop.run_until(5.03);
  EXPECT_EQ(loop.reaction(), SafetyAction::kLand);
  EXPECT_GT(loop.battery().expected_voltage_v - loop.battery().voltage_v, 1.0);
  FaultDrill motor;
  motor.kind = FaultKind::kMotorLoss;
  motor.rotor = 4;  // a quadrotor has rotors 0..3
  EXPECT_THROW(loop.add_fault(motor), std::invalid_argument);
}

// ---- The mission executor's hooks ----

// Hovering at `p` (map frame) from `t_s` on.
Trajectory hover_at(double t_s, const Vec3& p) {
  VecX t(2), yaw = VecX::Zero(2);
  t << t_s, t_s + 100.0;
  Points P(2, 3), Z = Points::Zero(2, 3);
  P.row(0) = P.row(1) = p.transpose();
  return Trajectory(t, P, Z, Z, yaw);
}

// A repaired plan set in the hover is flown at once, without a reaction.
TEST(ClosedLoop, SetMissionFliesToTheNewPlan) {
  const Room room;
  ClosedLoop loop = room.loop(room.flight(6.0));
  loop.run_until(4.0);  // hovering at (3, 2, 1.5)
  const Vec3 target = -kMapOrigin + Vec3(3.6, 2.5, 1.8);
  EXPECT_THROW(loop.set_mission(hover_at(loop.t_s() + 0.5, target)), std::invalid_argument);
  loop.set_mission(hover_at(loop.t_s(), target));
  EXPECT_EQ(loop.reaction(), SafetyAction::kNone);
  loop.run_until(9.0);
  ASSERT_FALSE(loop.collision());
  EXPECT_EQ(loop.reaction(), SafetyAction::kNone);
  const Vec3 p = loop.vehicle().state().p_world - kMapOrigin;
  EXPECT_LT((p - target).norm(), 0.1);
  EXPECT_LT((loop.records().back().p_des_map - target).norm(), 1e-9);
}

// While a reaction is flown the mission cannot be replaced.
TEST(ClosedLoop, SetMissionIsRefusedDuringAReaction) {
  const Room room;
  ClosedLoop loop = room.loop(room.flight(6.0));
  loop.run_until(4.0);
  loop.command(OperatorCommand::kTerminateTrajectory);
  loop.run_until(4.1);
  ASSERT_EQ(loop.reaction(), SafetyAction::kTerminateTrajectory);
  EXPECT_THROW(loop.set_mission(hover_at(loop.t_s(), -kMapOrigin + Vec3(4.0, 2.0, 1.5))),
               std::runtime_error);
}

// A landing set as the mission ends in a touchdown; a return to takeoff after a repaired plan
// flies the way flown back to the takeoff point.
TEST(ClosedLoop, SetMissionKeepsTouchdownAndReturnHome) {
  const Room room;
  {
    ClosedLoop loop = room.loop(room.flight(6.0));
    loop.run_until(4.0);
    const double rest = room.params.vehicle.rest_height_m;
    const Vec3 over = -kMapOrigin + Vec3(3.0, 2.0, 1.5),
               below = -kMapOrigin + Vec3(3.0, 2.0, rest - 0.3);
    const Trajectory landing = min_jerk({over, below}, {5.0});
    // The same landing shifted to begin now.
    const int n = 501;
    VecX ts(n), yaws = VecX::Zero(n);
    Points P(n, 3), V(n, 3), A(n, 3);
    for (int k = 0; k < n; ++k) {
      const BodyState b = landing.at(0.01 * k);
      ts[k] = loop.t_s() + 0.01 * k;
      P.row(k) = b.p_world.transpose(), V.row(k) = b.v_world.transpose(),
      A.row(k) = b.a_world.transpose();
    }
    loop.set_mission(Trajectory(ts, P, V, A, yaws));
    loop.run_until(20.0);
    EXPECT_FALSE(loop.collision());
    EXPECT_EQ(loop.end(), FlightEnd::kTouchdown);
  }
  ClosedLoop loop = room.loop(room.flight(6.0));
  loop.run_until(4.0);
  loop.set_mission(hover_at(loop.t_s(), -kMapOrigin + Vec3(4.0, 2.5, 1.5)));
  loop.run_until(8.0);
  loop.set_operator_link(false);
  loop.run_until(60.0);
  EXPECT_EQ(loop.reaction(), SafetyAction::kReturnToTakeoff);
  ASSERT_EQ(loop.end(), FlightEnd::kTouchdown);
  EXPECT_FALSE(loop.collision());
  EXPECT_LT((loop.vehicle().state().p_world - Vec3(3.0, 2.0, 0.0)).head<2>().norm(), 0.3);
}

// The newest depth frame: one ray per pixel, unit, placed at the camera.
TEST(ClosedLoop, KeepsTheNewestDepthFrame) {
  Room room;
  room.params.sensors.depth.rate_hz = 3.0;
  ClosedLoop loop = room.loop(room.flight(6.0));
  EXPECT_TRUE(std::isnan(loop.depth_frame().stamp_s));
  loop.run_until(4.0);
  const DepthFrame& f = loop.depth_frame();
  const DepthCameraParams& cam = room.params.sensors.depth;
  const Eigen::Index n = Eigen::Index(cam.width) * cam.height;
  ASSERT_EQ(f.directions_map.rows(), n);
  ASSERT_EQ(f.range_m.size(), n);
  ASSERT_EQ(Eigen::Index(f.supported.size()), n);
  EXPECT_GT(f.stamp_s, 3.0);
  EXPECT_LE(f.stamp_s, 4.0);
  EXPECT_LT((f.origin_map - loop.estimate_map().p_world).norm(), 0.5);
  int returns = 0, supported = 0;
  for (Eigen::Index k = 0; k < n; ++k) {
    EXPECT_NEAR(f.directions_map.row(k).norm(), 1.0, 1e-9);
    returns += std::isfinite(f.range_m[k]);
    supported += f.supported[size_t(k)];
    if (f.supported[size_t(k)]) {
      EXPECT_TRUE(std::isfinite(f.range_m[k]));
    }
  }
  EXPECT_GT(supported, n / 2);  // the room's walls fill the view
  EXPECT_GE(returns, supported);
}

TEST(ClosedLoop, RefusesBadSettings) {
  const Room room;
  ClosedLoopParams p = room.params;
  p.dt_s = 0.0;
  EXPECT_THROW(ClosedLoop(room.world, {}, Dust{}, room.map, room.points, room.flight(), p, 0),
               std::invalid_argument);
  p = room.params;
  p.takeoff_sigma[3] = -1.0;
  EXPECT_THROW(ClosedLoop(room.world, {}, Dust{}, room.map, room.points, room.flight(), p, 0),
               std::invalid_argument);
  p = room.params;
  p.control_every = 10;  // 50 Hz control, the tracker still set for 100 Hz
  EXPECT_THROW(ClosedLoop(room.world, {}, Dust{}, room.map, room.points, room.flight(), p, 0),
               std::invalid_argument);
}

}  // namespace
}  // namespace dronument
