// SPDX-License-Identifier: BSD-3-Clause
#include <cmath>
#include <cstring>
#include <limits>

#include <gtest/gtest.h>

#include "dronument/dynamics/contact.hpp"
#include "dronument/dynamics/multirotor.hpp"
#include "dronument/dynamics/run.hpp"
#include "dronument/dynamics/wind_field.hpp"

using namespace dronument;

namespace {

constexpr double kNoFloor = -std::numeric_limits<double>::infinity();

// A vehicle at `p_world`, at rest, its rotors at `rotor_speed` (hover when negative).
Multirotor vehicle_at(const Vec3& p_world, double rotor_speed = -1.0,
                      const MultirotorParams& params = {}) {
  Multirotor v(params);
  MultirotorState s;
  s.p_world = p_world;
  s.rotor_speed_rad_s = RotorVector::Constant(
      params.rotor_count, rotor_speed < 0.0 ? hover_rotor_speed_rad_s(params) : rotor_speed);
  v.set_state(s);
  return v;
}

MultirotorParams without_drag() {
  MultirotorParams p;
  p.min_rotor_speed_rad_s = 0.0;
  p.body_drag_linear_n_s_per_m.setZero();
  p.body_drag_quadratic_n_s2_per_m2.setZero();
  return p;
}

// Front-left, rear-left, rear-right, front-right in the default X layout.
RotorVector yawing(const Multirotor& v, double delta) {
  return v.hover_command() - delta * v.rotor_spins();
}

World wall_and_floor() {
  std::vector<Primitive> p;
  p.push_back(Primitive::make_box({-5.0, -5.0, -0.3}, {10.0, 5.0, 0.0}, "floor"));
  p.push_back(Primitive::make_box({2.0, -5.0, 0.0}, {2.5, 5.0, 4.0}, "wall"));
  return World(p, "wall");
}

}  // namespace

TEST(Dynamics, DefaultsHoverAtAboutHalfTheMaximumThrust) {
  const MultirotorParams p;
  const double share = std::pow(hover_rotor_speed_rad_s(p) / p.max_rotor_speed_rad_s, 2);
  EXPECT_GT(share, 0.50);
  EXPECT_LT(share, 0.60);
  EXPECT_DOUBLE_EQ(p.mass_kg, 5.0);
  EXPECT_EQ(Multirotor(p).rotor_count(), 4);
}

TEST(Dynamics, HoverHoldsWithinAMillimetreForTenSeconds) {
  for (const int rotors : {4, 6}) {
    MultirotorParams params;
    params.rotor_count = rotors;
    params.thrust_coefficient_n_per_rad2_s2 *= 4.0 / rotors;
    Multirotor v = vehicle_at({1.0, 2.0, 5.0}, -1.0, params);
    for (int k = 0; k < 5000; ++k) v.step(0.002, v.hover_command());
    EXPECT_LT((v.state().p_world - Vec3(1.0, 2.0, 5.0)).norm(), 1e-3) << rotors << " rotors";
    EXPECT_LT(v.state().omega_body.norm(), 1e-9);
    const MultirotorOutputs out = v.outputs();
    EXPECT_NEAR(out.specific_force_body_mps2.z(), params.gravity_mps2, 1e-9);
    // Mechanical power: sum of km * T * omega.
    const double w = hover_rotor_speed_rad_s(params);
    EXPECT_NEAR(out.mechanical_power_w,
                params.mass_kg * params.gravity_mps2 * params.torque_coefficient_m * w, 1e-6);
  }
}

TEST(Dynamics, FreeFallFollowsGravityWhileAirborne) {
  const MultirotorParams p = without_drag();
  Multirotor v = vehicle_at({0.0, 0.0, 30.0}, 0.0, p);
  const RotorVector off = RotorVector::Zero(4);
  for (int k = 1; k <= 1000; ++k) {
    v.step(0.002, off, Vec3::Zero(), 0.0);
    const double t = 0.002 * k;
    ASSERT_NEAR(v.state().p_world.z(), 30.0 - 0.5 * p.gravity_mps2 * t * t, 1e-9);
  }
  EXPECT_FALSE(v.on_floor());
  EXPECT_NEAR(v.outputs().specific_force_body_mps2.norm(), 0.0, 1e-12);
}

TEST(Dynamics, MotorLagReaches63PercentAfterOneTimeConstant) {
  const MultirotorParams p;
  Multirotor v = vehicle_at({0.0, 0.0, 5.0}, 200.0, p);
  const RotorVector cmd = RotorVector::Constant(4, 800.0);
  for (int k = 0; k < 15; ++k) v.step(0.002, cmd);  // 0.03 s
  const double share = (v.state().rotor_speed_rad_s[0] - 200.0) / 600.0;
  EXPECT_NEAR(share, 1.0 - std::exp(-1.0), 1e-6);
}

TEST(Dynamics, CwRotorsFasterYawTheBodyCounterClockwise) {
  for (const double delta : {20.0, -20.0}) {
    Multirotor v = vehicle_at({0.0, 0.0, 5.0});
    for (int k = 0; k < 250; ++k) v.step(0.002, yawing(v, delta));
    // CW rotors (spin -1) speed up for delta > 0: their reaction torque turns the body CCW.
    EXPECT_GT(delta * v.state().omega_body.z(), 0.1);
    EXPECT_GT(delta * v.outputs().torque_body_nm.z(), 0.0);
    EXPECT_LT(std::abs(v.state().omega_body.x()) + std::abs(v.state().omega_body.y()), 1e-9);
  }
}

TEST(Dynamics, CommandsAreSaturatedToTheMotorRange) {
  const MultirotorParams p;
  Multirotor v = vehicle_at({0.0, 0.0, 5.0});
  for (int k = 0; k < 500; ++k) {
    v.step(0.002, RotorVector::Constant(4, 5000.0));
    ASSERT_LE(v.state().rotor_speed_rad_s.maxCoeff(), p.max_rotor_speed_rad_s + 1e-9);
  }
  EXPECT_NEAR(v.state().rotor_speed_rad_s.minCoeff(), p.max_rotor_speed_rad_s, 1e-6);
  for (int k = 0; k < 500; ++k) v.step(0.002, RotorVector::Constant(4, -300.0));
  EXPECT_NEAR(v.state().rotor_speed_rad_s.maxCoeff(), p.min_rotor_speed_rad_s, 1e-6);
}

TEST(Dynamics, BodyDragGivesTheTerminalVelocity) {
  MultirotorParams p;
  p.min_rotor_speed_rad_s = 0.0;
  Multirotor v = vehicle_at({0.0, 0.0, 1000.0}, 0.0, p);
  for (int k = 0; k < 10000; ++k) v.step(0.002, RotorVector::Zero(4));
  // c1 v + c2 v^2 = m g
  const double c1 = p.body_drag_linear_n_s_per_m.z(), c2 = p.body_drag_quadratic_n_s2_per_m2.z();
  const double terminal =
      (-c1 + std::sqrt(c1 * c1 + 4.0 * c2 * p.mass_kg * p.gravity_mps2)) / (2.0 * c2);
  EXPECT_NEAR(-v.state().v_world.z(), terminal, 1e-6 * terminal);
  // Hovering in a steady wind of 1 m/s, the air pushes with body and rotor drag.
  Multirotor drifting = vehicle_at({0.0, 0.0, 5.0});
  drifting.step(1e-9, drifting.hover_command(), {1.0, 0.0, 0.0});
  const double push_n = p.body_drag_linear_n_s_per_m.x() + p.body_drag_quadratic_n_s2_per_m2.x() +
                        4.0 * p.rotor_drag_n_s_per_m_rad * hover_rotor_speed_rad_s(p);
  EXPECT_NEAR(drifting.outputs().a_world_mps2.x(), push_n / p.mass_kg, 1e-6);
}

TEST(Dynamics, GroundEffectAddsThrustNearTheFloor) {
  const MultirotorParams p;
  auto thrust_at = [&](double z) {
    Multirotor v = vehicle_at({0.0, 0.0, z});
    v.step(1e-6, v.hover_command(), Vec3::Zero(), 0.0);
    return v.outputs().rotor_thrust_n[0];
  };
  const double far = thrust_at(20.0), near = thrust_at(p.rest_height_m + 0.05);
  const double height = p.rest_height_m + 0.05 + p.rotor_height_m;
  const double ratio = p.propeller_radius_m / (4.0 * height);
  EXPECT_NEAR(near / far, 1.0 / (1.0 - ratio * ratio), 1e-4);
  EXPECT_GT(near, far * 1.02);
  EXPECT_NEAR(far, p.mass_kg * p.gravity_mps2 / 4.0, 1e-3);
  // Clipped right at the floor.
  EXPECT_LE(thrust_at(p.rest_height_m) / far, p.ground_effect_max_gain + 1e-9);
}

TEST(Dynamics, Rk4ErrorShrinksSixteenfoldWhenTheStepHalves) {
  auto fly = [](double dt) {
    Multirotor v = vehicle_at({0.0, 0.0, 5.0}, 500.0);
    RotorVector cmd = v.hover_command();
    cmd[0] += 60.0;
    cmd[1] -= 30.0;
    const int steps = int(std::lround(1.0 / dt));
    for (int k = 0; k < steps; ++k) v.step(dt, cmd, {0.5, -0.3, 0.0});
    Eigen::Matrix<double, 13, 1> x;
    const MultirotorState& s = v.state();
    x << s.p_world, s.v_world, s.q_world_body.coeffs(), s.omega_body;
    return x;
  };
  const auto a = fly(0.01), b = fly(0.005), c = fly(0.0025);
  const double ratio = (a - b).norm() / (b - c).norm();
  EXPECT_GT(ratio, 12.0);
  EXPECT_LT(ratio, 20.0);
}

TEST(Dynamics, GuardTouchingAWallIsACollision) {
  const World world = wall_and_floor();
  const MultirotorParams p;
  const ContactMonitor contact(world, p);
  Multirotor v(p);
  MultirotorState s;
  s.p_world = {1.0, 0.0, 1.5};
  s.v_world = {1.0, 0.0, 0.0};
  s.rotor_speed_rad_s = v.hover_command();
  v.set_state(s);
  const RotorCommands commands = v.hover_command().transpose().replicate(2000, 1);
  const MultirotorRun r = run(v, commands, 0.002, nullptr, Vec3::Zero(), 0.0, &contact);
  ASSERT_TRUE(r.collision.has_value());
  EXPECT_EQ(r.collision->label, "wall");
  EXPECT_LT(r.steps, 2000);
  // The guard rim (0.45 m) reaches x = 2 when the centre is near x = 1.55.
  EXPECT_NEAR(r.collision->p_world.x(), 2.0 - p.guard_radius_m, 0.01);
  EXPECT_GE(r.collision->contact_world.x(), 2.0);
  EXPECT_EQ(r.t_s.size(), r.steps);
}

TEST(Dynamics, StandingAndGentleLandingAreNoCollision) {
  const World world = wall_and_floor();
  const MultirotorParams p;
  const ContactMonitor contact(world, p);
  // Standing with idling rotors.
  Multirotor standing = vehicle_at({0.0, 0.0, p.rest_height_m}, p.min_rotor_speed_rad_s);
  const RotorCommands idle = RotorVector::Zero(4).transpose().replicate(1000, 1);
  MultirotorRun r = run(standing, idle, 0.002, nullptr, Vec3::Zero(), 0.0, &contact);
  EXPECT_FALSE(r.collision.has_value());
  EXPECT_TRUE(standing.on_floor());
  EXPECT_NEAR(standing.state().p_world.z(), p.rest_height_m, 1e-12);
  EXPECT_NEAR(standing.outputs().specific_force_body_mps2.z(), p.gravity_mps2, 1e-9);
  // Sinking at 0.9 of the hover thrust from 1 m: a gentle touchdown, then standing.
  Multirotor landing = vehicle_at({0.0, 0.0, 1.0});
  const RotorCommands sink =
      (landing.hover_command() * std::sqrt(0.9)).transpose().replicate(2000, 1);
  r = run(landing, sink, 0.002, nullptr, Vec3::Zero(), 0.0, &contact);
  EXPECT_FALSE(r.collision.has_value());
  EXPECT_TRUE(landing.on_floor());
  EXPECT_NEAR(landing.state().v_world.norm(), 0.0, 1e-12);
  // Dropped from 3 m with the rotors off: a crash on the floor.
  MultirotorParams off = p;
  off.min_rotor_speed_rad_s = 0.0;
  Multirotor dropped = vehicle_at({0.0, 0.0, 3.0}, 0.0, off);
  r = run(dropped, RotorVector::Zero(4).transpose().replicate(2000, 1), 0.002, nullptr,
          Vec3::Zero(), 0.0, &contact);
  ASSERT_TRUE(r.collision.has_value());
  EXPECT_EQ(r.collision->label, "floor");
  EXPECT_GT(r.collision->speed_mps, p.max_touchdown_speed_mps);
}

TEST(Dynamics, SlidingOnTheFloorStopsByFriction) {
  const MultirotorParams p;
  Multirotor v(p);
  MultirotorState s;
  s.p_world = {0.0, 0.0, p.rest_height_m};
  s.v_world = {1.0, 0.0, 0.0};
  s.rotor_speed_rad_s = RotorVector::Constant(4, p.min_rotor_speed_rad_s);
  v.set_state(s);
  for (int k = 0; k < 500; ++k) v.step(0.002, RotorVector::Zero(4), Vec3::Zero(), 0.0);
  EXPECT_NEAR(v.state().v_world.norm(), 0.0, 1e-12);
  // Braked at about mu g: stopped after about 1 / (mu g) seconds, v^2 / (2 mu g) metres.
  EXPECT_NEAR(v.state().p_world.x(), 1.0 / (2.0 * p.floor_friction * p.gravity_mps2), 0.02);
}

// Standing on the floor at 0.8 of the hover thrust with a strong pitching torque: the torque
// tips the airframe within each step and the legs set it back. What an IMU integrates (the
// samples at the steps' ends plus the floor's impulses) must show a vehicle at rest, as the
// true state does: no velocity, no rotation. A sampled state after the levelling alone, with
// the levelling counted as an impulse, shows a rotation and a velocity that grow.
TEST(Dynamics, AnImuOnTheFloorFeelsNoMotionUnderATippingTorque) {
  const MultirotorParams p;
  Multirotor v = vehicle_at({0.0, 0.0, p.rest_height_m}, p.min_rotor_speed_rad_s);
  RotorVector cmd = v.hover_command() * std::sqrt(0.8);
  cmd[0] *= 1.25, cmd[1] *= 0.7;  // front-left faster, rear-left slower: pitching and rolling
  const double dt = 0.002;
  Vec3 a_before = Vec3::Zero(), omega_before = Vec3::Zero();  // at rest, standing
  Vec3 dv = Vec3::Zero(), dtheta = Vec3::Zero();
  for (int k = 0; k < 1500; ++k) {
    v.step(dt, cmd, Vec3::Zero(), 0.0);
    const Vec3 a = v.outputs().a_world_mps2, omega = v.state().omega_body;
    dv += 0.5 * dt * (a_before + a) + v.floor_dv_world_mps();
    dtheta += 0.5 * dt * (omega_before + omega) + v.floor_dtheta_body_rad();
    a_before = a, omega_before = omega;
  }
  ASSERT_TRUE(v.on_floor());
  EXPECT_LT(v.state().v_world.norm(), 1e-9);
  EXPECT_LT(dv.norm(), 1e-6);
  EXPECT_LT(dtheta.head<2>().norm(), 1e-6);
  // The heading turns with the rotors' drag torque: the gyros see that turn.
  const Eigen::Matrix3d R = v.state().q_world_body.toRotationMatrix();
  EXPECT_GT(std::abs(dtheta.z()), 1.0);
  EXPECT_NEAR(std::remainder(dtheta.z() - std::atan2(R(1, 0), R(0, 0)), 2.0 * M_PI), 0.0, 1e-4);
}

TEST(Dynamics, GustsAreTheSameForTheSameSeed) {
  WindFieldParams params;
  params.gust_sigma_mps = Vec3(1.0, 1.0, 0.5);
  params.seed = 7;
  WindField a(params), b(params);
  params.seed = 8;
  WindField c(params);
  const Points ga = a.gusts(50000, 0.02), gb = b.gusts(50000, 0.02), gc = c.gusts(50000, 0.02);
  EXPECT_EQ(std::memcmp(ga.data(), gb.data(), sizeof(double) * ga.size()), 0);
  EXPECT_NE(std::memcmp(ga.data(), gc.data(), sizeof(double) * ga.size()), 0);
  // Stationary spread near the requested sigma (500 correlation times).
  for (int axis = 0; axis < 3; ++axis) {
    const double rms = std::sqrt(ga.col(axis).squaredNorm() / double(ga.rows()));
    EXPECT_NEAR(rms, params.gust_sigma_mps[axis], 0.15 * params.gust_sigma_mps[axis]);
  }
  a.reset(7);
  EXPECT_EQ(a.gusts(10, 0.02), ga.topRows(10));
}

TEST(Dynamics, StackEffectEntersAtTheDoorsAndLeavesAtTheWindows) {
  const WindField field(church_stack_effect(8.0));
  EXPECT_GT(field.steady_at(Vec3(0.5, 0.0, 1.5)).x(), 0.1);
  EXPECT_GT(field.steady_at(Vec3(7.5, -8.5, 1.5)).y(), 0.1);
  // Below a north clerestory window the air rises towards it and out.
  const Vec3 below_window = field.steady_at(Vec3(2.5, 4.5, 8.0));
  EXPECT_GT(below_window.y(), 0.0);
  EXPECT_GT(below_window.z(), 0.0);
  // Speed at the west door's centre: flow / (2 pi a^2).
  const WindOpening& door = field.params().openings[0];
  const Vec3 centre = field.steady_at(door.p_world);
  EXPECT_NEAR(centre.x(), door.flow_m3_s / (2.0 * M_PI * door.radius_m * door.radius_m), 0.05);
}

TEST(Dynamics, BadInputThrowsInvalidArgument) {
  Multirotor v;
  const RotorVector hover = v.hover_command();
  EXPECT_THROW(v.step(0.0, hover), std::invalid_argument);
  EXPECT_THROW(v.step(-0.01, hover), std::invalid_argument);
  EXPECT_THROW(v.step(std::nan(""), hover), std::invalid_argument);
  RotorVector bad = hover;
  bad[2] = std::nan("");
  EXPECT_THROW(v.step(0.002, bad), std::invalid_argument);
  EXPECT_THROW(v.step(0.002, RotorVector::Constant(6, 500.0)), std::invalid_argument);
  EXPECT_THROW(v.step(0.002, hover, Vec3(std::nan(""), 0, 0)), std::invalid_argument);
  EXPECT_THROW(v.step(0.002, hover, Vec3::Zero(), std::nan("")), std::invalid_argument);
  MultirotorState s;
  s.rotor_speed_rad_s = RotorVector::Zero(6);
  EXPECT_THROW(v.set_state(s), std::invalid_argument);
  MultirotorParams p;
  p.mass_kg = 0.0;
  EXPECT_THROW(Multirotor{p}, std::invalid_argument);
  p = {};
  p.rotor_count = 5;
  EXPECT_THROW(Multirotor{p}, std::invalid_argument);
  p = {};
  p.max_rotor_speed_rad_s = p.min_rotor_speed_rad_s;
  EXPECT_THROW(Multirotor{p}, std::invalid_argument);
  WindFieldParams w;
  w.openings.push_back({Vec3::Zero(), Vec3(2.0, 0.0, 0.0), 1.0, 1.0});
  EXPECT_THROW(WindField{w}, std::invalid_argument);
  WindField calm;
  EXPECT_THROW(calm.advance(0.0), std::invalid_argument);
  const RotorCommands three_columns = RotorCommands::Zero(3, 3);
  EXPECT_THROW(run(v, three_columns, 0.002), std::invalid_argument);
  try {
    v.step(0.002, RotorVector::Constant(6, 500.0));
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("expected 4 rotor commands, got 6"), std::string::npos);
  }
}
