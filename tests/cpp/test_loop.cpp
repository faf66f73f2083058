// SPDX-License-Identifier: BSD-3-Clause
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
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
  }
  std::vector<unsigned char> b(v.size() * sizeof(double));
  std::memcpy(b.data(), v.data(), b.size());
  return b;
}

TEST(ClosedLoop, FliesTakeoffHoverLegAndLandingOnTheLocalization) {
  const Room room;
  const Trajectory desired = room.flight();
  ClosedLoop loop = room.loop(desired);
  loop.run_until(desired.t_end() + 1.0);  // the reference holds its end, below the floor
  ASSERT_FALSE(loop.collision()) << loop.collision()->label;
  const auto& r = loop.records();
  ASSERT_EQ(r.size(), size_t(std::lround((desired.t_end() + 1.0 - desired.t_begin()) / 0.01)));
  EXPECT_EQ(r.back().fused_status, FusedStatus::kLocal);
  for (const ClosedLoopRecord& x : r) {
    EXPECT_TRUE(x.estimate_valid);
    EXPECT_NE(x.control_status, ControlStatus::kInvalidInput);
  }
  const double rest_z_map = room.params.vehicle.rest_height_m - kMapOrigin.z();
  const double tracking = rmse(r, false, rest_z_map), fused = rmse(r, true, rest_z_map);
  RecordProperty("tracking_rmse_m", std::to_string(tracking));
  RecordProperty("fused_rmse_m", std::to_string(fused));
  std::printf("tracking RMSE %.4f m, fused RMSE %.4f m\n", tracking, fused);
  // Measured (seed 7): tracking 0.026 m, fused 0.017 m.
  EXPECT_LT(tracking, 0.05);
  EXPECT_LT(fused, 0.035);
  // Landed: at rest on the floor near the leg's end.
  EXPECT_TRUE(loop.vehicle().on_floor());
  EXPECT_NEAR(loop.vehicle().state().p_world.x(), 5.0, 0.15);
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

TEST(ClosedLoop, ANanEstimateGivesInvalidInputAndAFiniteCommand) {
  const Room room;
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
  const Room room;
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
}

}  // namespace
}  // namespace dronument
