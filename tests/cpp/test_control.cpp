// SPDX-License-Identifier: BSD-3-Clause
#include <cmath>
#include <limits>
#include <stdexcept>

#include <gtest/gtest.h>

#include "dronument/control/flight_control.hpp"
#include "dronument/control/mixer.hpp"
#include "dronument/control/rate_controller.hpp"
#include "dronument/control/so3_controller.hpp"
#include "dronument/dynamics/multirotor.hpp"

using namespace dronument;

namespace {

constexpr double kDt = 0.002;  // dynamics, rate loop and mixer at 500 Hz
constexpr int kSo3Every = 5;   // SO(3) controller at 100 Hz
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

StateEstimate perfect_estimate(const Multirotor& v) {
  const MultirotorState& s = v.state();
  return {s.p_world, s.v_world, s.q_world_body, s.omega_body};
}

// Dynamics + SO(3) controller + rate loop + mixer, fed the true state (no estimator).
struct Loop {
  MultirotorParams params;
  Multirotor vehicle;
  FlightControl control;

  explicit Loop(const So3ControllerParams& so3_params = {})
      : vehicle(params), control(so3_params, {}, params, kSo3Every) {}

  void start(const Vec3& p_world, const Vec3& v_world = Vec3::Zero()) {
    vehicle.set_state(start_state(p_world, v_world));
  }
  MultirotorState start_state(const Vec3& p_world, const Vec3& v_world) const {
    MultirotorState s;
    s.p_world = p_world;
    s.v_world = v_world;
    s.rotor_speed_rad_s = vehicle.hover_command();
    return s;
  }
  void step(const TrackingReference& reference) {
    const FlightControlOutput out = control.step(perfect_estimate(vehicle), reference, kDt);
    vehicle.step(kDt, out.rotor_speed_cmd_rad_s);
  }
  const So3Command& command() const { return control.last_command(); }
  const Vec3& p() const { return vehicle.state().p_world; }
};

TrackingReference hold(const Vec3& p_world, double heading_rad = 0.0) {
  TrackingReference r;
  r.p_world = p_world;
  r.heading_rad = heading_rad;
  return r;
}

// A circle of `radius_m` about `centre` flown counter-clockwise at `speed_mps`.
TrackingReference on_circle(const Vec3& centre, double radius_m, double speed_mps, double t_s) {
  const double w = speed_mps / radius_m, c = std::cos(w * t_s), s = std::sin(w * t_s);
  TrackingReference r;
  r.p_world = centre + radius_m * Vec3(c, s, 0.0);
  r.v_world = radius_m * w * Vec3(-s, c, 0.0);
  r.a_world = -radius_m * w * w * Vec3(c, s, 0.0);
  r.j_world = radius_m * w * w * w * Vec3(s, -c, 0.0);
  return r;
}

// Position RMSE over [2 s, 20 s] of the 2 m, 2.5 m/s circle.
double circle_rmse(bool feedforward) {
  So3ControllerParams p;
  p.acceleration_feedforward = p.jerk_feedforward = feedforward;
  Loop loop(p);
  const Vec3 centre(0.0, 0.0, 2.0);
  const TrackingReference r0 = on_circle(centre, 2.0, 2.5, 0.0);
  loop.start(r0.p_world, r0.v_world);
  double sum = 0.0;
  long count = 0;
  for (long k = 0; k < 10000; ++k) {
    const TrackingReference r = on_circle(centre, 2.0, 2.5, k * kDt);
    loop.step(r);
    if (k * kDt >= 2.0) {
      sum += (loop.p() - on_circle(centre, 2.0, 2.5, (k + 1) * kDt).p_world).squaredNorm();
      ++count;
    }
  }
  return std::sqrt(sum / count);
}

bool finite(const So3Command& c) {
  return std::isfinite(c.thrust_n) && c.omega_body_rad_s.allFinite() &&
         c.q_world_body_des.coeffs().allFinite() && c.a_thrust_world_mps2.allFinite() &&
         std::isfinite(c.tilt_des_rad);
}

}  // namespace

TEST(Control, HoverHoldsWithinOneCentimetre) {
  Loop loop;
  const Vec3 p0(1.0, -2.0, 3.0);
  loop.start(p0);
  double worst = 0.0;
  for (int k = 0; k < 5000; ++k) {
    loop.step(hold(p0));
    worst = std::max(worst, (loop.p() - p0).norm());
  }
  EXPECT_LT(worst, 0.01);
  EXPECT_EQ(loop.command().status, ControlStatus::kOk);
  EXPECT_FALSE(loop.command().tilt_limited || loop.command().thrust_limited);
}

TEST(Control, HoldsAHeading) {
  Loop loop;
  const Vec3 p0(0.0, 0.0, 2.0);
  loop.start(p0);
  for (int k = 0; k < 2500; ++k) loop.step(hold(p0, 1.0));
  const Eigen::Matrix3d R = loop.vehicle.state().q_world_body.toRotationMatrix();
  EXPECT_NEAR(std::atan2(R(1, 0), R(0, 0)), 1.0, 0.01);
  EXPECT_LT((loop.p() - p0).norm(), 0.02);
}

TEST(Control, MetreStepsSettleWithoutMuchOvershoot) {
  for (int axis : {0, 2}) {
    Loop loop;
    const Vec3 p0(0.0, 0.0, 2.0);
    const Vec3 goal = p0 + Vec3::Unit(axis);
    loop.start(p0);
    double overshoot = 0.0, settled_s = 0.0;
    for (int k = 0; k < 2500; ++k) {
      loop.step(hold(goal));
      overshoot = std::max(overshoot, loop.p()[axis] - goal[axis]);
      if ((loop.p() - goal).norm() > 0.02) settled_s = (k + 1) * kDt;
    }
    // Measured: horizontal 1.6 cm over, within 2 cm from 2.23 s on; vertical no overshoot,
    // 1.71 s. Asserted with margin: 4 cm (1 cm vertical) and 3 s.
    EXPECT_LT(overshoot, axis == 2 ? 0.01 : 0.04) << "axis " << axis;
    EXPECT_LT(settled_s, 3.0) << "axis " << axis;
    EXPECT_LT((loop.p() - goal).norm(), 0.005) << "axis " << axis;
  }
}

TEST(Control, CircleIsTrackedBetterWithFeedForward) {
  const double with = circle_rmse(true), without = circle_rmse(false);
  // Measured: 4.5 cm with the acceleration and jerk feed-forward (1.0 cm of it without the
  // model's drag, which the controller does not know), 48.9 cm without. Asserted: 6 cm, and
  // at most a fifth of the error without feed-forward.
  EXPECT_LT(with, 0.06);
  EXPECT_LT(with, 0.2 * without);
  RecordProperty("rmse_with_feedforward_m", std::to_string(with));
  RecordProperty("rmse_without_feedforward_m", std::to_string(without));
}

TEST(Control, TiltBeyondNinetyDegreesIsReportedWithALevelCommand) {
  const So3Controller so3;
  StateEstimate s;
  s.q_world_body = Eigen::AngleAxisd(0.7, Vec3::UnitZ()) * Eigen::AngleAxisd(0.3, Vec3::UnitX());
  TrackingReference r;
  r.a_world = Vec3(5.0, 0.0, -15.0);  // the desired force points below the horizon
  const So3Command c = so3.update(s, r);
  EXPECT_EQ(c.status, ControlStatus::kUnreachableTilt);
  ASSERT_TRUE(finite(c));
  EXPECT_NEAR(c.thrust_n, so3.hover_thrust_n(), 1e-9);
  const Eigen::Matrix3d R_d = c.q_world_body_des.toRotationMatrix();
  EXPECT_NEAR(R_d(2, 2), 1.0, 1e-12);                        // level
  EXPECT_NEAR(std::atan2(R_d(1, 0), R_d(0, 0)), 0.7, 1e-9);  // at the current heading
  EXPECT_LT(c.omega_body_rad_s.x(), 0.0);                    // rolling back towards level
}

TEST(Control, LargeHorizontalDemandIsTiltLimited) {
  const So3Controller so3;
  TrackingReference r;
  r.a_world = Vec3(0.0, 200.0, 0.0);
  const So3Command c = so3.update(StateEstimate{}, r);
  EXPECT_EQ(c.status, ControlStatus::kOk);
  EXPECT_TRUE(c.tilt_limited);
  EXPECT_FALSE(c.thrust_limited);
  EXPECT_NEAR(c.tilt_des_rad, so3.params().max_tilt_rad, 1e-9);
  EXPECT_NEAR(c.a_thrust_world_mps2.z(), 9.81, 1e-9);  // the vertical part is kept
  EXPECT_LT(c.omega_body_rad_s.x(), 0.0);              // roll right-wing-up towards +y
}

TEST(Control, ThrustIsCappedAtTheThrottleLimit) {
  const So3Controller so3;
  TrackingReference r;
  r.a_world = Vec3(3.0, 0.0, 30.0);
  const So3Command c = so3.update(StateEstimate{}, r);
  EXPECT_EQ(c.status, ControlStatus::kOk);
  EXPECT_TRUE(c.thrust_limited);
  EXPECT_NEAR(c.thrust_n, 0.9 * so3.max_thrust_n(), 1e-9);
  EXPECT_NEAR(c.tilt_des_rad, 0.0, 1e-12);  // the vertical part took it all
}

TEST(Control, NonFiniteInputGivesInvalidStatusAndAFiniteCommand) {
  const So3Controller so3;
  for (int which = 0; which < 5; ++which) {
    StateEstimate s;
    TrackingReference r;
    if (which == 0) s.p_world.x() = kNaN;
    if (which == 1) s.v_world.z() = std::numeric_limits<double>::infinity();
    if (which == 2) s.q_world_body.coeffs().setConstant(kNaN);
    if (which == 3) s.omega_body.y() = kNaN;
    if (which == 4) r.heading_rad = kNaN;
    const So3Command c = so3.update(s, r);
    EXPECT_EQ(c.status, ControlStatus::kInvalidInput) << which;
    EXPECT_TRUE(finite(c)) << which;
    EXPECT_NEAR(c.thrust_n, so3.hover_thrust_n(), 1e-9) << which;
  }
  RateController rate;
  const RateCommand t = rate.update(Vec3::Zero(), Vec3(kNaN, 0.0, 0.0), kDt);
  EXPECT_TRUE(t.invalid_input);
  EXPECT_TRUE(t.torque_body_nm.allFinite());
  EXPECT_THROW(Mixer().mix(kNaN, Vec3::Zero()), std::invalid_argument);
}

TEST(Control, MixerReproducesThrustAndTorquesWhenUnsaturated) {
  for (const int rotors : {4, 6, 8}) {
    MultirotorParams p;
    p.rotor_count = rotors;
    const Mixer mixer(p);
    const Wrench w(p.mass_kg * p.gravity_mps2, 0.8, -0.5, 0.1);
    const MixerOutput out = mixer.mix(w);
    EXPECT_FALSE(out.saturated()) << rotors;
    EXPECT_LT((out.achieved - w).norm(), 1e-10) << rotors;
    // Through the dynamics: the rotors at those speeds give the same wrench.
    Multirotor v(p);
    MultirotorState s;
    s.rotor_speed_rad_s = out.rotor_speed_cmd_rad_s;
    v.set_state(s);
    v.step(1e-9, out.rotor_speed_cmd_rad_s);
    const MultirotorOutputs f = v.outputs();
    EXPECT_NEAR(f.force_body_n.z(), w[0], 1e-5) << rotors;
    EXPECT_LT((f.torque_body_nm - w.tail<3>()).norm(), 1e-5) << rotors;
  }
}

TEST(Control, MixerKeepsRollAndPitchThenThrustThenYaw) {
  const Mixer mixer;
  const double hover = 5.0 * 9.81;
  // Yaw beyond the room left: only yaw gives.
  MixerOutput out = mixer.mix(hover, Vec3(0.5, 0.0, 5.0));
  EXPECT_TRUE(out.yaw_limited);
  EXPECT_FALSE(out.thrust_limited || out.roll_pitch_limited);
  EXPECT_NEAR(out.achieved[0], hover, 1e-9);
  EXPECT_NEAR(out.achieved[1], 0.5, 1e-9);
  EXPECT_GT(out.achieved[3], 0.0);
  EXPECT_LT(out.achieved[3], 5.0);
  // Full thrust with a roll torque: the thrust moves down, the roll torque is kept.
  out = mixer.mix(4.0 * mixer.max_rotor_thrust_n(), Vec3(2.0, 0.0, 0.0));
  EXPECT_TRUE(out.thrust_limited);
  EXPECT_FALSE(out.roll_pitch_limited);
  EXPECT_NEAR(out.achieved[1], 2.0, 1e-9);
  EXPECT_LE(out.rotor_speed_cmd_rad_s.maxCoeff(), 1000.0 + 1e-9);
  // A roll torque no rotor pair can give: scaled down, thrust at the middle of the range.
  out = mixer.mix(hover, Vec3(100.0, 0.0, 0.0));
  EXPECT_TRUE(out.roll_pitch_limited);
  EXPECT_GT(out.achieved[1], 5.0);
  EXPECT_GE(out.rotor_speed_cmd_rad_s.minCoeff(), 80.0 - 1e-9);
}

TEST(Control, PositiveYawTorqueSpeedsUpTheClockwiseRotors) {
  // The dynamics' test: CW rotors (spin -1) faster turn the body counter-clockwise.
  Multirotor v;
  const Mixer mixer;
  const MixerOutput out = mixer.mix(5.0 * 9.81, Vec3(0.0, 0.0, 0.2));
  const RotorVector spin = v.rotor_spins();
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(out.rotor_speed_cmd_rad_s[i] > hover_rotor_speed_rad_s({}), spin[i] < 0.0) << i;
  }
  MultirotorState s;
  s.p_world = Vec3(0.0, 0.0, 5.0);
  s.rotor_speed_rad_s = out.rotor_speed_cmd_rad_s;
  v.set_state(s);
  for (int k = 0; k < 100; ++k) v.step(kDt, out.rotor_speed_cmd_rad_s);
  EXPECT_GT(v.state().omega_body.z(), 0.1);
}

TEST(Control, RateIntegralIsClampedAndFrozenWhileSaturated) {
  RateController rate;
  for (int k = 0; k < 5000; ++k) rate.update(Vec3(1.0, 1.0, 1.0), Vec3::Zero(), kDt);
  EXPECT_LT((rate.integral_rad_s2() - rate.params().integral_limit_rad_s2).norm(), 1e-12);
  rate.reset();
  for (int k = 0; k < 100; ++k) rate.update(Vec3(1.0, 1.0, 1.0), Vec3::Zero(), kDt, true);
  EXPECT_EQ(rate.integral_rad_s2().norm(), 0.0);
}

TEST(Control, BadParamsAreRefused) {
  So3ControllerParams p;
  p.kp_per_s2.x() = 0.0;
  EXPECT_THROW(So3Controller{p}, std::invalid_argument);
  p = {};
  p.max_tilt_rad = 1.6;
  EXPECT_THROW(So3Controller{p}, std::invalid_argument);
  p = {};
  p.throttle_limit = 0.5;  // the default vehicle hovers at 55 %
  EXPECT_THROW(So3Controller{p}, std::invalid_argument);
  MultirotorParams vehicle;
  vehicle.mass_kg = -1.0;
  EXPECT_THROW(So3Controller({}, vehicle), std::invalid_argument);
  EXPECT_THROW(Mixer{vehicle}, std::invalid_argument);
  RateControllerParams r;
  r.kp_per_s.z() = -1.0;
  EXPECT_THROW(RateController{r}, std::invalid_argument);
}

TEST(Control, BatchPerfectStateLoopMatchesTheStepwiseOne) {
  Loop loop;
  const Vec3 centre(0.0, 0.0, 2.0);
  const TrackingReference r0 = on_circle(centre, 2.0, 2.5, 0.0);
  const MultirotorState start = loop.start_state(r0.p_world, r0.v_world);
  loop.vehicle.set_state(start);
  std::vector<TrackingReference> refs;
  for (long k = 0; k < 2000; ++k) refs.push_back(on_circle(centre, 2.0, 2.5, k * kDt));
  Points stepwise(Eigen::Index(refs.size()), 3);
  for (size_t k = 0; k < refs.size(); ++k) {
    loop.step(refs[k]);
    stepwise.row(Eigen::Index(k)) = loop.p().transpose();
  }
  FlightControl batch_control({}, {}, loop.params, kSo3Every);
  const Points batch = fly_with_perfect_state(loop.params, batch_control, start, refs, kDt);
  EXPECT_EQ(batch, stepwise);  // the same arithmetic in the same order
  EXPECT_THROW(FlightControl({}, {}, loop.params, 0), std::invalid_argument);
  EXPECT_THROW(fly_with_perfect_state(loop.params, batch_control, start, refs, 0.0),
               std::invalid_argument);
}
