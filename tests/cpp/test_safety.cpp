// SPDX-License-Identifier: BSD-3-Clause
// The safety supervisor rule by rule on synthetic time (10 ms steps, no clock, no vehicle), and
// the battery model's energy balance and sag.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <utility>

#include "dronument/safety/battery.hpp"
#include "dronument/safety/safety_supervisor.hpp"

namespace dronument {
namespace {

constexpr double kDt = 0.01;
constexpr double kDeg = 0.017453292519943295;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using A = SafetyAction;
using S = SafetyState;
using C = OperatorCommand;

std::set<std::pair<S, S>> listed_transitions() {
  std::set<std::pair<S, S>> out;
  for (const SafetyTransition& t : safety_transitions()) out.insert({t.from, t.to});
  return out;
}

/// A flight on a 10 ms grid with healthy inputs: the live streams are stamped at every step.
/// Every transition taken is checked against the published transition table.
struct Flight {
  explicit Flight(const SafetyParams& params = {}) : supervisor(params) {}

  SafetySupervisor supervisor;
  SafetyInputs in;
  long k = 0;
  bool estimate_live = true, link_live = true, lidar_live = true, imu_live = true;
  std::set<std::pair<S, S>> listed = listed_transitions();

  double t() const { return k * kDt; }

  /// One step at t(); one-shot inputs (command, switch, touchdown) are cleared afterwards.
  const SafetyStatus& step() {
    const double t_s = t();
    if (estimate_live) in.estimate_time_s = t_s;
    if (link_live) in.operator_heartbeat_s = t_s;
    if (lidar_live) in.lidar.last_message_s = t_s;
    if (imu_live) in.imu.last_message_s = t_s;
    in.range_down.last_message_s = in.range_up.last_message_s = in.depth.last_message_s = t_s;
    const S before = supervisor.state();
    const SafetyStatus& s = supervisor.step(t_s, in);
    if (s.state != before) {
      EXPECT_TRUE(listed.count({before, s.state}))
          << "unlisted transition " << name(before) << " -> " << name(s.state) << " at " << t_s;
    }
    in.command = C::kNone;
    in.controller_switched = false;
    in.touchdown = false;
    ++k;
    return s;
  }
  /// Steps for `seconds` (rounded to whole steps); returns the last status.
  const SafetyStatus& run(double seconds) {
    const long n = std::lround(seconds / kDt);
    for (long i = 1; i < n; ++i) step();
    return step();
  }
  const SafetyStatus& command(C c) {
    in.command = c;
    return step();
  }
  /// Runs until the action differs from `action` (at most `limit_s`); returns the time of the
  /// first step that differs, NaN if none did.
  double until_not(A action, double limit_s) {
    const long end = k + std::lround(limit_s / kDt);
    while (k < end) {
      const double t_s = t();
      if (step().action != action) return t_s;
    }
    return kNaN;
  }
};

bool has_cause(const SafetyStatus& s, SafetyCheck check) {
  return std::any_of(s.causes.begin(), s.causes.end(),
                     [&](const SafetyCause& c) { return c.check == check; });
}

// ---- Settings ----

TEST(SafetyParams, DefaultsAreTheControlManagersThresholds) {
  const SafetyParams p;
  EXPECT_DOUBLE_EQ(p.position_error_land_m, 1.5);
  EXPECT_DOUBLE_EQ(p.position_error_failsafe_m, 2.5);
  EXPECT_DOUBLE_EQ(p.position_error_warn_m, 0.75);
  EXPECT_DOUBLE_EQ(p.estimate_timeout_s, 0.1);
  EXPECT_DOUBLE_EQ(p.innovation_land_m, 1.5);
  EXPECT_NEAR(p.innovation_heading_land_rad, 90 * kDeg, 1e-12);
  EXPECT_NEAR(p.tilt_land_rad, 75 * kDeg, 1e-12);
  EXPECT_NEAR(p.tilt_error_disarm_rad, 20 * kDeg, 1e-12);
  EXPECT_DOUBLE_EQ(p.tilt_error_disarm_s, 0.5);
  EXPECT_NEAR(p.heading_error_land_rad, 90 * kDeg, 1e-12);
  EXPECT_NEAR(p.heading_error_warn_rad, 45 * kDeg, 1e-12);
  EXPECT_DOUBLE_EQ(p.throttle_land, 0.8);
  EXPECT_DOUBLE_EQ(p.throttle_land_s, 1.0);
  EXPECT_DOUBLE_EQ(p.escalation_spacing_s, 2.0);
  EXPECT_DOUBLE_EQ(p.mute_after_switch_s, 1.0);
  // The bumper is measured ahead along the motion from the guard's rim, not all around as the
  // control manager's 1.2 m: paths planned 5 cm off the surfaces pass within 1.2 m of them.
  EXPECT_DOUBLE_EQ(p.obstacle_margin_m, 0.3);
  EXPECT_NO_THROW(validate(p));
}

void expect_rejected(SafetyParams p, const std::string& field) {
  try {
    SafetySupervisor s(p);
    ADD_FAILURE() << "accepted a bad " << field;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
  }
}

TEST(SafetyParams, BadValuesAreRefusedNamingTheField) {
  SafetyParams p;
  p.position_error_land_m = -1.0;
  expect_rejected(p, "position_error_land_m");
  p = {};
  p.position_error_failsafe_m = 1.0;  // below the landing threshold
  expect_rejected(p, "position_error_land_m");
  p = {};
  p.estimate_timeout_s = kNaN;
  expect_rejected(p, "estimate_timeout_s");
  p = {};
  p.lidar.timeout_s = 0.0;
  expect_rejected(p, "lidar.timeout_s");
  p = {};
  p.throttle_land = 1.5;
  expect_rejected(p, "throttle_land");
  p = {};
  p.min_height_m = 5.0;
  p.max_height_m = 2.0;
  expect_rejected(p, "min_height_m");
  p = {};
  p.link_loss_action = static_cast<SafetyAction>(42);
  expect_rejected(p, "link_loss_action");
  p = {};
  p.icp_rejected_land = 2;
  expect_rejected(p, "icp_rejected_land");
}

TEST(SafetySupervisor, TimeMustBeFiniteAndNotGoBack) {
  SafetySupervisor s;
  SafetyInputs in;
  EXPECT_THROW(s.step(kNaN, in), std::invalid_argument);
  s.step(1.0, in);
  EXPECT_NO_THROW(s.step(1.0, in));
  EXPECT_THROW(s.step(0.99, in), std::invalid_argument);
}

// ---- Nominal flight ----

TEST(SafetySupervisor, HealthyFlightRaisesNothing) {
  Flight f;
  for (int i = 0; i < 3000; ++i) {
    const SafetyStatus& s = f.step();
    ASSERT_EQ(s.action, A::kNone) << (s.causes.empty() ? "" : s.causes.front().message);
    ASSERT_EQ(s.state, S::kNominal);
    ASSERT_TRUE(s.causes.empty());
  }
  EXPECT_EQ(f.supervisor.status().mode, FlightMode::kAutonomous);
}

TEST(SafetySupervisor, PureSameInputsSameOutputs) {
  Flight a, b;
  for (int i = 0; i < 500; ++i) {
    const double e = 3.0 * std::sin(0.01 * i);
    a.in.position_error_m = b.in.position_error_m = std::abs(e);
    const SafetyStatus& sa = a.step();
    const SafetyStatus& sb = b.step();
    ASSERT_EQ(sa.action, sb.action);
    ASSERT_EQ(sa.state, sb.state);
    ASSERT_EQ(sa.causes.size(), sb.causes.size());
  }
}

// ---- Control checks: each threshold just below and just above ----

TEST(SafetySupervisor, PositionErrorWarnsLandsAndFailsafes) {
  Flight f;
  f.in.position_error_m = 0.74;
  EXPECT_EQ(f.step().action, A::kNone);
  f.in.position_error_m = 0.76;
  EXPECT_EQ(f.step().action, A::kWarn);
  EXPECT_EQ(f.supervisor.state(), S::kWarning);
  f.in.position_error_m = 1.49;
  EXPECT_EQ(f.step().action, A::kWarn);
  f.in.position_error_m = 0.1;
  EXPECT_EQ(f.step().state, S::kNominal);  // a warning clears with its cause
  f.in.position_error_m = 1.51;
  const SafetyStatus& s = f.step();
  EXPECT_EQ(s.action, A::kLand);
  EXPECT_EQ(s.state, S::kLanding);
  ASSERT_FALSE(s.causes.empty());
  EXPECT_EQ(s.causes.front().check, SafetyCheck::kPositionError);

  Flight g;
  g.in.position_error_m = 2.49;
  EXPECT_EQ(g.step().action, A::kLand);
  Flight h;
  h.in.position_error_m = 2.51;
  EXPECT_EQ(h.step().action, A::kFailsafeLand);  // the first reaction needs no spacing
}

TEST(SafetySupervisor, TiltHeadingAndInnovationThresholds) {
  struct Case {
    double SafetyInputs::*field;
    double below, above;
    A action;
  } cases[] = {
      {&SafetyInputs::tilt_rad, 74 * kDeg, 76 * kDeg, A::kLand},
      {&SafetyInputs::heading_error_rad, 44 * kDeg, 46 * kDeg, A::kWarn},
      {&SafetyInputs::heading_error_rad, 89 * kDeg, 91 * kDeg, A::kLand},
      {&SafetyInputs::heading_error_rad, -89 * kDeg, -91 * kDeg, A::kLand},
      {&SafetyInputs::innovation_m, 1.49, 1.51, A::kLand},
      {&SafetyInputs::innovation_heading_rad, 89 * kDeg, 91 * kDeg, A::kLand},
      {&SafetyInputs::position_cov_trace_m2, 0.24, 0.26, A::kWarn},
      {&SafetyInputs::position_cov_trace_m2, 0.99, 1.01, A::kLand},
      {&SafetyInputs::mcl_fused_disagreement_m, 0.49, 0.51, A::kWarn},
      {&SafetyInputs::mcl_fused_disagreement_m, 0.99, 1.01, A::kFailsafeLand},
  };
  for (const Case& c : cases) {
    Flight f;
    f.run(0.5);
    f.in.*c.field = c.below;
    const A before = f.step().action;
    EXPECT_LT(before, c.action) << c.below;
    f.in.*c.field = c.above;
    EXPECT_EQ(f.step().action, c.action) << c.above;  // within the step of the crossing
  }
}

TEST(SafetySupervisor, TiltErrorHeldHalfASecondDisarms) {
  Flight f;
  f.run(1.0);
  f.in.tilt_error_rad = 19 * kDeg;
  EXPECT_EQ(f.run(3.0).action, A::kNone);
  f.in.tilt_error_rad = 21 * kDeg;
  const double onset = f.t();
  EXPECT_EQ(f.run(0.3).action, A::kNone);
  f.in.tilt_error_rad = 0.0;  // an interrupted run starts again
  f.step();
  f.in.tilt_error_rad = 21 * kDeg;
  const double restart = f.t();
  EXPECT_GT(restart, onset);
  const double disarmed = f.until_not(A::kNone, 2.0);
  EXPECT_NEAR(disarmed - restart, 0.5, 1e-9);
  EXPECT_EQ(f.supervisor.status().action, A::kDisarm);
  EXPECT_EQ(f.supervisor.state(), S::kDisarmed);
  EXPECT_TRUE(has_cause(f.supervisor.status(), SafetyCheck::kTiltError));
}

TEST(SafetySupervisor, ThrottleSaturatedForASecondLands) {
  Flight f;
  f.in.throttle = 0.79;
  EXPECT_EQ(f.run(5.0).action, A::kNone);
  f.in.throttle = 0.81;
  const double onset = f.t();
  const double landed = f.until_not(A::kNone, 3.0);
  EXPECT_NEAR(landed - onset, 1.0, 1e-9);
  EXPECT_EQ(f.supervisor.status().action, A::kLand);
}

TEST(SafetySupervisor, ChecksNeedTheVehicleAirborne) {
  Flight f;
  f.in.airborne = false;
  f.in.position_error_m = 5.0;
  f.in.tilt_rad = 1.5;
  f.in.inside_safety_area = false;
  f.in.obstacle_distance_m = 0.1;
  f.in.battery.remaining_time_s = 1.0;
  EXPECT_EQ(f.run(2.0).action, A::kNone);
}

TEST(SafetySupervisor, UnknownValuesFailTheirChecks) {
  Flight f;
  f.in.position_error_m = kNaN;
  EXPECT_EQ(f.step().action, A::kFailsafeLand);
  Flight g;
  g.in.obstacle_distance_m = kNaN;
  EXPECT_EQ(g.step().action, A::kHold);
  Flight h;
  h.in.height_above_ground_m = kNaN;  // an unknown way down: not enough battery for it
  h.in.battery.remaining_time_s = 1e6;
  EXPECT_EQ(h.step().action, A::kLand);
  EXPECT_TRUE(has_cause(h.supervisor.status(), SafetyCheck::kBatteryLandTime));
}

// ---- Muting after a controller or tracker switch ----

TEST(SafetySupervisor, ControlChecksAreMutedForASecondAfterASwitch) {
  Flight f;
  f.run(1.0);
  f.in.controller_switched = true;
  f.in.position_error_m = 2.0;
  const double onset = f.t();
  const SafetyStatus& first = f.step();
  EXPECT_TRUE(first.muted);
  EXPECT_EQ(first.action, A::kNone);
  const double landed = f.until_not(A::kNone, 3.0);
  EXPECT_NEAR(landed - onset, 1.0, 1e-9);
  EXPECT_EQ(f.supervisor.status().action, A::kLand);
  EXPECT_FALSE(f.supervisor.status().muted);
}

TEST(SafetySupervisor, PersistenceStartsAfterTheMute) {
  Flight f;
  f.in.controller_switched = true;
  f.in.throttle = 0.9;
  const double onset = f.t();
  const double landed = f.until_not(A::kNone, 5.0);
  EXPECT_NEAR(landed - onset, 2.0, 1e-9);  // 1 s muted, then 1 s of saturation
}

TEST(SafetySupervisor, EstimationAndLinkChecksAreNotMuted) {
  Flight f;
  f.run(1.0);
  f.in.controller_switched = true;
  f.in.estimate_valid = false;
  EXPECT_EQ(f.step().action, A::kFailsafeLand);
}

// ---- Estimation ----

TEST(SafetySupervisor, MissingEstimateFailsafesWithinOneCycle) {
  Flight f;
  f.run(1.0);
  f.estimate_live = false;
  const double last = f.t() - kDt;
  const double reacted = f.until_not(A::kNone, 1.0);
  EXPECT_NEAR(reacted - last, 0.11, 1e-9);  // age 0.10 passes, 0.11 fails
  EXPECT_EQ(f.supervisor.status().action, A::kFailsafeLand);
  EXPECT_TRUE(has_cause(f.supervisor.status(), SafetyCheck::kEstimateMissing));
}

TEST(SafetySupervisor, MclAmbiguousWarnsAndLostLandsAfterASecond) {
  Flight f;
  f.in.mcl = MclHealth::kAmbiguous;
  EXPECT_EQ(f.step().action, A::kWarn);
  f.in.mcl = MclHealth::kLost;
  const double onset = f.t();
  const double landed = f.until_not(A::kNone, 3.0);
  EXPECT_NEAR(landed - onset, 1.0, 1e-9);
  EXPECT_EQ(f.supervisor.status().action, A::kLand);
}

TEST(SafetySupervisor, ADivergedEstimateWarnsAndLandsWithoutPositionIfItStaysDiverged) {
  // Recovered within the grace time: a warning only, cleared with the flag.
  Flight brief;
  brief.in.estimate_diverged = true;
  EXPECT_EQ(brief.step().action, A::kWarn);
  EXPECT_TRUE(has_cause(brief.supervisor.status(), SafetyCheck::kEstimateDiverged));
  EXPECT_EQ(brief.run(1.5).action, A::kWarn);
  brief.in.estimate_diverged = false;
  EXPECT_EQ(brief.step().action, A::kNone);
  // Diverged for diverged_s (2 s): the position is not to be trusted.
  Flight f;
  f.in.estimate_diverged = true;
  const double onset = f.t();
  const double landed = f.until_not(A::kWarn, 3.0);
  EXPECT_NEAR(landed - onset, 2.0, 1e-9);
  EXPECT_EQ(f.supervisor.status().action, A::kFailsafeLand);
  EXPECT_TRUE(has_cause(f.supervisor.status(), SafetyCheck::kEstimateDiverged));
  // An MCL estimate far from a state flagged diverged is the recovery: a warning, and the
  // diverged rule's clock keeps running.
  Flight recovering;
  recovering.in.estimate_diverged = true;
  recovering.in.mcl_fused_disagreement_m = 3.0;
  EXPECT_EQ(recovering.step().action, A::kWarn);
  EXPECT_TRUE(has_cause(recovering.supervisor.status(), SafetyCheck::kDisagreement));
  recovering.in.estimate_diverged = false;  // not flagged: the position is not to be trusted
  EXPECT_EQ(recovering.step().action, A::kFailsafeLand);
  // The reaction is a setting.
  SafetyParams p;
  p.diverged_s = 0.5;
  p.diverged_action = A::kLand;
  Flight quick(p);
  quick.in.estimate_diverged = true;
  EXPECT_NEAR(quick.until_not(A::kWarn, 3.0), 0.5, 1e-9);
  EXPECT_EQ(quick.supervisor.status().action, A::kLand);
}

TEST(SafetySupervisor, RunsOfRejectedIcpResults) {
  Flight f;
  f.in.icp_rejected_run = 4;
  EXPECT_EQ(f.step().action, A::kNone);
  f.in.icp_rejected_run = 5;
  EXPECT_EQ(f.step().action, A::kWarn);
  f.in.icp_rejected_run = 19;
  EXPECT_EQ(f.step().action, A::kWarn);
  f.in.icp_rejected_run = 20;
  EXPECT_EQ(f.step().action, A::kLand);
}

// ---- Sensors ----

TEST(SafetySupervisor, SensorTimeoutFrozenAndRate) {
  Flight f;
  f.run(1.0);
  f.lidar_live = false;
  const double last = f.t() - kDt;
  const double reacted = f.until_not(A::kNone, 1.0);
  EXPECT_NEAR(reacted - last, 0.31, 1e-9);
  EXPECT_EQ(f.supervisor.status().action, A::kLand);
  EXPECT_TRUE(has_cause(f.supervisor.status(), SafetyCheck::kSensorTimeout));
  EXPECT_NE(f.supervisor.status().causes.front().message.find("lidar"), std::string::npos);

  Flight g;
  g.in.imu.frozen = true;
  EXPECT_EQ(g.step().action, A::kLand);
  Flight h;
  h.in.depth.frozen = true;  // depth-camera frozen frames: stop
  EXPECT_EQ(h.step().action, A::kHold);
  Flight blackout;
  blackout.in.depth.blank = true;  // depth-camera blackout: stop
  EXPECT_EQ(blackout.step().action, A::kHold);
  EXPECT_TRUE(has_cause(blackout.supervisor.status(), SafetyCheck::kSensorBlank));
  Flight r;
  r.in.depth.rate_hz = 15.5;
  EXPECT_EQ(r.step().action, A::kNone);
  r.in.depth.rate_hz = 14.5;
  EXPECT_EQ(r.step().action, A::kWarn);
  EXPECT_TRUE(has_cause(r.supervisor.status(), SafetyCheck::kSensorRate));
  Flight absent;
  absent.in.range_up.present = false;
  absent.in.range_up.frozen = true;
  EXPECT_EQ(absent.step().action, A::kNone);
}

// ---- Battery, area, obstacles ----

TEST(SafetySupervisor, BatteryLowCriticalSagAndTimeLeft) {
  Flight f;
  f.in.battery.state_of_charge = 0.31;
  EXPECT_EQ(f.step().action, A::kNone);
  f.in.battery.state_of_charge = 0.29;
  EXPECT_EQ(f.step().action, A::kWarn);
  f.in.battery.state_of_charge = 0.14;
  EXPECT_EQ(f.step().action, A::kLand);
  EXPECT_TRUE(has_cause(f.supervisor.status(), SafetyCheck::kBatteryCritical));

  Flight sag;
  sag.in.battery.expected_voltage_v = 22.0;
  sag.in.battery.voltage_v = 21.1;
  EXPECT_EQ(sag.step().action, A::kNone);
  sag.in.battery.voltage_v = 20.9;
  EXPECT_EQ(sag.step().action, A::kLand);
  EXPECT_TRUE(has_cause(sag.supervisor.status(), SafetyCheck::kBatterySag));

  // 4 m up and 20 m out: landing 8 s, return 28 s, reserve 30 s.
  Flight home;
  home.in.height_above_ground_m = 4.0;
  home.in.distance_to_takeoff_m = 20.0;
  home.in.battery.remaining_time_s = 58.5;
  EXPECT_EQ(home.step().action, A::kNone);
  EXPECT_DOUBLE_EQ(home.supervisor.status().time_to_land_s, 8.0);
  EXPECT_DOUBLE_EQ(home.supervisor.status().time_to_return_s, 28.0);
  home.in.battery.remaining_time_s = 57.5;
  EXPECT_EQ(home.step().action, A::kReturnToTakeoff);
  home.in.battery.remaining_time_s = 37.5;
  EXPECT_EQ(home.step().action, A::kReturnToTakeoff);  // land waits for the 2 s spacing
  EXPECT_TRUE(home.supervisor.status().escalation_pending);
  EXPECT_TRUE(has_cause(home.supervisor.status(), SafetyCheck::kBatteryLandTime));
  EXPECT_EQ(home.run(2.0).action, A::kLand);
}

TEST(SafetySupervisor, SafetyAreaHeightLimitsAndObstacles) {
  SafetyParams p;
  p.min_height_m = 0.5;
  p.max_height_m = 10.0;
  Flight f(p);
  f.in.z_world_m = 9.99;
  EXPECT_EQ(f.step().action, A::kNone);
  f.in.z_world_m = 10.01;
  EXPECT_EQ(f.step().action, A::kLand);
  EXPECT_TRUE(has_cause(f.supervisor.status(), SafetyCheck::kHeightLimit));
  Flight low(p);
  low.in.z_world_m = 0.49;
  EXPECT_EQ(low.step().action, A::kLand);
  Flight area;
  area.in.inside_safety_area = false;
  EXPECT_EQ(area.step().action, A::kLand);
  // Bumper 0.3 m plus a 0.8 m stopping distance.
  Flight ob;
  ob.in.stopping_distance_m = 0.8;
  ob.in.obstacle_distance_m = 1.11;
  EXPECT_EQ(ob.step().action, A::kNone);
  ob.in.obstacle_distance_m = 1.09;
  EXPECT_EQ(ob.step().action, A::kHold);
  EXPECT_TRUE(has_cause(ob.supervisor.status(), SafetyCheck::kObstacle));
}

// ---- Latching and escalation ----

TEST(SafetySupervisor, ReactionsLatchAndNeverFallByThemselves) {
  Flight f;
  f.in.obstacle_distance_m = 0.2;
  EXPECT_EQ(f.step().action, A::kHold);
  f.in.obstacle_distance_m = 10.0;
  EXPECT_EQ(f.run(10.0).action, A::kHold);
  EXPECT_TRUE(f.supervisor.status().causes.empty());
  EXPECT_EQ(clear_condition(A::kWarn), ClearCondition::kCauseClears);
  EXPECT_EQ(clear_condition(A::kHold), ClearCondition::kOperator);
  EXPECT_EQ(clear_condition(A::kFailsafeLand), ClearCondition::kOperator);
  EXPECT_EQ(clear_condition(A::kDisarm), ClearCondition::kNever);
  const SafetyStatus& resumed = f.command(C::kAutonomous);
  EXPECT_EQ(resumed.command_result, CommandResult::kAccepted);
  EXPECT_EQ(resumed.state, S::kNominal);
}

TEST(SafetySupervisor, AutomaticEscalationsAreTwoSecondsApart) {
  Flight f;
  f.in.position_error_m = 1.6;
  const double landed = f.t();
  EXPECT_EQ(f.step().action, A::kLand);
  f.run(0.5);
  f.in.position_error_m = 2.6;
  const SafetyStatus& waiting = f.step();
  EXPECT_EQ(waiting.action, A::kLand);
  EXPECT_TRUE(waiting.escalation_pending);
  EXPECT_EQ(waiting.demanded, A::kFailsafeLand);
  const double failsafe = f.until_not(A::kLand, 3.0);
  EXPECT_NEAR(failsafe - landed, 2.0, 1e-9);
  EXPECT_EQ(f.supervisor.status().action, A::kFailsafeLand);
}

TEST(SafetySupervisor, DisarmDoesNotWaitForTheSpacing) {
  Flight f;
  f.in.position_error_m = 1.6;
  f.step();
  f.in.tilt_error_rad = 30 * kDeg;
  const double onset = f.t();
  const double disarmed = f.until_not(A::kLand, 2.0);
  EXPECT_NEAR(disarmed - onset, 0.5, 1e-9);  // under the 2 s spacing
  EXPECT_EQ(f.supervisor.status().action, A::kDisarm);
}

TEST(SafetySupervisor, OperatorEscalationClimbsOneRungAndIsSpaced) {
  Flight f;
  f.run(1.0);
  EXPECT_EQ(f.command(C::kEscalate).action, A::kHold);
  const SafetyStatus& twice = f.command(C::kEscalate);  // pressed again within 2 s
  EXPECT_EQ(twice.command_result, CommandResult::kRefused);
  EXPECT_EQ(twice.action, A::kHold);
  f.run(1.98);
  EXPECT_EQ(f.command(C::kEscalate).command_result, CommandResult::kAccepted);
  EXPECT_EQ(f.supervisor.status().action, A::kLand);
  f.run(2.0);
  EXPECT_EQ(f.command(C::kEscalate).action, A::kFailsafeLand);
  f.run(2.0);
  EXPECT_EQ(f.command(C::kEscalate).command_result, CommandResult::kRefused);
  EXPECT_EQ(f.supervisor.status().action, A::kFailsafeLand);
}

// ---- The operator ----

TEST(SafetySupervisor, EveryReactionCanBeOrderedByTheOperator) {
  const std::pair<C, A> orders[] = {{C::kHold, A::kHold},
                                    {C::kTerminateTrajectory, A::kTerminateTrajectory},
                                    {C::kReturnToTakeoff, A::kReturnToTakeoff},
                                    {C::kLand, A::kLand},
                                    {C::kFailsafeLand, A::kFailsafeLand},
                                    {C::kDisarm, A::kDisarm}};
  for (const auto& [command, action] : orders) {
    Flight f;
    f.run(1.0);
    const SafetyStatus& s = f.command(command);
    EXPECT_EQ(s.command_result, CommandResult::kAccepted) << name(command);
    EXPECT_EQ(s.action, action) << name(command);  // at once, in the step of the command
    if (action != A::kDisarm) {
      EXPECT_TRUE(has_cause(s, SafetyCheck::kOperatorCommand));
    }
  }
}

TEST(SafetySupervisor, AnOrderCannotUndercutAnActiveCause) {
  Flight f;
  f.in.position_error_m = 1.6;
  EXPECT_EQ(f.step().action, A::kLand);
  const SafetyStatus& refused = f.command(C::kHold);
  EXPECT_EQ(refused.command_result, CommandResult::kRefused);
  EXPECT_NE(refused.command_message.find("land"), std::string::npos);
  EXPECT_EQ(refused.action, A::kLand);
  EXPECT_EQ(f.command(C::kAutonomous).command_result, CommandResult::kRefused);
  f.in.position_error_m = 0.2;  // the cause clears: the operator may lower the reaction
  const SafetyStatus& lowered = f.command(C::kHold);
  EXPECT_EQ(lowered.command_result, CommandResult::kAccepted);
  EXPECT_EQ(lowered.action, A::kHold);
  EXPECT_EQ(f.command(C::kReturnToTakeoff).action, A::kReturnToTakeoff);  // rises are at once
}

TEST(SafetySupervisor, TakeoverIsAcceptedAtEveryStage) {
  const C orders[] = {C::kNone, C::kHold,        C::kTerminateTrajectory, C::kReturnToTakeoff,
                      C::kLand, C::kFailsafeLand};
  for (C order : orders) {
    Flight f;
    f.in.position_error_m = 0.9;  // a warning throughout
    f.run(1.0);
    if (order != C::kNone) f.command(order);
    const SafetyStatus& s = f.command(C::kTakeover);
    EXPECT_EQ(s.command_result, CommandResult::kAccepted) << name(order);
    EXPECT_EQ(s.state, S::kOperatorControl) << name(order);
    EXPECT_EQ(s.mode, FlightMode::kManual);
    EXPECT_EQ(s.action, A::kWarn);
  }
  // Also while a check holds its reaction: in manual mode that check only warns.
  Flight f;
  f.in.position_error_m = 2.0;
  EXPECT_EQ(f.step().action, A::kLand);
  EXPECT_EQ(f.command(C::kTakeover).state, S::kOperatorControl);
  EXPECT_EQ(f.run(5.0).action, A::kWarn);
  EXPECT_EQ(f.command(C::kAutonomous).command_result, CommandResult::kRefused);
  f.in.position_error_m = 0.1;
  EXPECT_EQ(f.command(C::kSemiAutonomous).command_result, CommandResult::kAccepted);
  EXPECT_EQ(f.supervisor.status().mode, FlightMode::kSemiAutonomous);
  EXPECT_EQ(f.supervisor.state(), S::kNominal);
}

TEST(SafetySupervisor, ManualModeStillDisarmsOnAFlip) {
  SafetyParams p;
  p.initial_mode = FlightMode::kManual;
  Flight f(p);
  EXPECT_EQ(f.step().state, S::kOperatorControl);
  f.in.tilt_error_rad = 40 * kDeg;
  EXPECT_EQ(f.run(0.6).action, A::kDisarm);
}

TEST(SafetySupervisor, DisarmIsFinal) {
  Flight f;
  f.command(C::kDisarm);
  EXPECT_EQ(f.supervisor.state(), S::kDisarmed);
  for (C c : {C::kTakeover, C::kAutonomous, C::kSemiAutonomous, C::kHold, C::kLand, C::kEscalate}) {
    const SafetyStatus& s = f.command(c);
    EXPECT_EQ(s.command_result, CommandResult::kRefused) << name(c);
    EXPECT_EQ(s.state, S::kDisarmed);
    EXPECT_EQ(s.action, A::kDisarm);
  }
  EXPECT_EQ(f.run(10.0).state, S::kDisarmed);
}

TEST(SafetySupervisor, TouchdownDisarms) {
  Flight f;
  f.command(C::kLand);
  f.run(3.0);
  f.in.touchdown = true;
  const SafetyStatus& s = f.step();
  EXPECT_EQ(s.state, S::kDisarmed);
  EXPECT_TRUE(has_cause(s, SafetyCheck::kTouchdown));
}

// ---- The operator link ----

TEST(SafetySupervisor, LinkLossHoldsThenReturns) {
  Flight f;
  f.run(1.0);
  f.link_live = false;
  const double last = f.t() - kDt;
  const double held = f.until_not(A::kNone, 3.0);
  EXPECT_NEAR(held - last, 1.01, 1e-9);
  EXPECT_EQ(f.supervisor.status().action, A::kHold);
  EXPECT_TRUE(has_cause(f.supervisor.status(), SafetyCheck::kOperatorLink));
  const double returned = f.until_not(A::kHold, 10.0);
  EXPECT_NEAR(returned - last, 6.01, 1e-9);
  EXPECT_EQ(f.supervisor.status().action, A::kReturnToTakeoff);
}

TEST(SafetySupervisor, LinkLossLandsWhenTheBatteryCannotReturn) {
  Flight f;
  f.in.distance_to_takeoff_m = 100.0;
  f.in.battery.remaining_time_s = 120.0;  // enough to stay, not to fly 100 s home plus reserve
  f.run(1.0);
  EXPECT_EQ(f.supervisor.status().action, A::kReturnToTakeoff);  // the battery check itself
  Flight g;
  g.in.distance_to_takeoff_m = 100.0;
  g.in.battery.remaining_time_s = 131.0;  // return 100 s + reserve 30 s: just enough
  g.run(1.0);
  EXPECT_EQ(g.supervisor.status().action, A::kNone);
  g.link_live = false;
  g.run(1.1);
  EXPECT_EQ(g.supervisor.status().action, A::kHold);
  g.in.battery.remaining_time_s = 129.0;
  g.run(5.0);
  EXPECT_EQ(g.supervisor.status().action, A::kLand);
}

TEST(SafetySupervisor, TakeoverDuringTheLinkLossHold) {
  Flight f;
  f.link_live = false;
  f.run(2.0);
  EXPECT_EQ(f.supervisor.status().action, A::kHold);
  f.link_live = true;
  const SafetyStatus& s = f.command(C::kTakeover);  // the command proves the link
  EXPECT_EQ(s.command_result, CommandResult::kAccepted);
  EXPECT_EQ(s.state, S::kOperatorControl);
  EXPECT_EQ(f.run(10.0).state, S::kOperatorControl);
}

TEST(SafetySupervisor, LinkLossActsAlsoInManualMode) {
  SafetyParams p;
  p.initial_mode = FlightMode::kManual;
  Flight f(p);
  f.in.position_error_m = 2.0;  // capped to a warning in manual
  EXPECT_EQ(f.run(1.0).action, A::kWarn);
  f.link_live = false;
  EXPECT_EQ(f.run(1.5).action, A::kHold);
  EXPECT_EQ(f.supervisor.status().mode, FlightMode::kManual);
}

TEST(SafetySupervisor, NoLinkRequiredNoLinkLoss) {
  SafetyParams p;
  p.operator_link_required = false;
  Flight f(p);
  f.link_live = false;
  EXPECT_EQ(f.run(20.0).action, A::kNone);
}

// ---- The transition table ----

TEST(SafetyTransitions, TableAndGraph) {
  const auto listed = listed_transitions();
  const S all[] = {S::kNominal,
                   S::kWarning,
                   S::kHold,
                   S::kTrajectoryTerminated,
                   S::kReturning,
                   S::kLanding,
                   S::kFailsafeLanding,
                   S::kOperatorControl,
                   S::kDisarmed};
  for (S s : all) {
    if (s == S::kDisarmed) continue;
    EXPECT_TRUE(listed.count({s, S::kDisarmed})) << name(s);
    if (s != S::kOperatorControl) {
      EXPECT_TRUE(listed.count({s, S::kOperatorControl})) << name(s);
    }
  }
  for (const SafetyTransition& t : safety_transitions()) {
    EXPECT_NE(t.from, S::kDisarmed) << "disarmed must be final";
    EXPECT_FALSE(t.trigger.empty());
  }
  // A reaction never falls to a lower one except by the operator.
  for (const SafetyTransition& t : safety_transitions()) {
    if (t.from >= S::kHold && t.from <= S::kFailsafeLanding && t.to < t.from) {
      EXPECT_NE(t.trigger.find("operator"), std::string::npos) << name(t.from) << name(t.to);
    }
  }
  const std::string dot = safety_transitions_dot();
  EXPECT_EQ(dot.rfind("digraph safety {", 0), 0u);
  for (S s : all) EXPECT_NE(dot.find(std::string("\"") + name(s) + "\""), std::string::npos);
}

// Every listed transition is taken: a flight brought into the edge's source state, then one
// stimulus (an operator command, an automatic cause or a cause clearing, each on a fresh
// flight), and the first change of state is the edge's target for at least one of them.
TEST(SafetyTransitions, EveryListedTransitionIsTaken) {
  using Stimulus = std::function<void(Flight&)>;
  auto reach = [](S s, Flight& f) {
    f.run(1.0);  // settled, the escalation spacing passed
    const std::map<S, C> by_command = {{S::kHold, C::kHold},
                                       {S::kTrajectoryTerminated, C::kTerminateTrajectory},
                                       {S::kReturning, C::kReturnToTakeoff},
                                       {S::kLanding, C::kLand},
                                       {S::kFailsafeLanding, C::kFailsafeLand},
                                       {S::kOperatorControl, C::kTakeover},
                                       {S::kDisarmed, C::kDisarm}};
    if (s == S::kWarning) {
      f.in.position_error_m = 1.0;
      f.step();
    } else if (by_command.count(s)) {
      f.command(by_command.at(s));
    }
    f.run(3.0);  // past the escalation spacing
  };
  std::vector<Stimulus> stimuli;
  for (int c = int(C::kTakeover); c <= int(C::kEscalate); ++c)
    stimuli.push_back([c](Flight& f) { f.in.command = C(c); });
  stimuli.push_back([](Flight& f) { f.in.position_error_m = 1.0; });  // warn
  stimuli.push_back([](Flight& f) { f.in.position_error_m = 0.0; });  // a warning clears
  stimuli.push_back([](Flight& f) {  // resumed with a warning active
    f.in.position_error_m = 1.0;
    f.in.command = C::kAutonomous;
  });
  stimuli.push_back([](Flight& f) { f.in.obstacle_distance_m = 0.0; });      // hold
  stimuli.push_back([](Flight& f) { f.lidar_live = false; });                // land
  stimuli.push_back([](Flight& f) { f.estimate_live = false; });             // failsafe landing
  stimuli.push_back([](Flight& f) { f.in.tilt_error_rad = 0.5; });           // disarm
  stimuli.push_back([](Flight& f) { f.in.touchdown = true; });               // disarm
  stimuli.push_back([](Flight& f) { f.link_live = false; });                 // hold, then return
  stimuli.push_back([](Flight& f) { f.in.battery.state_of_charge = 0.1; });  // land
  stimuli.push_back([](Flight& f) {
    f.in.battery.remaining_time_s = 10.0;  // too little left to return or to land
  });
  std::vector<std::string> missed;
  for (const SafetyTransition& edge : safety_transitions()) {
    bool taken = false;
    for (size_t i = 0; i < stimuli.size() && !taken; ++i) {
      Flight f;
      reach(edge.from, f);
      if (f.supervisor.state() != edge.from) continue;
      stimuli[i](f);
      for (int n = 0; n < 1000; ++n) {
        const S state = f.step().state;
        if (state != edge.from) {
          taken = state == edge.to;
          break;
        }
      }
    }
    if (!taken) missed.push_back(std::string(name(edge.from)) + " -> " + name(edge.to));
  }
  std::string list;
  for (const std::string& m : missed) list += m + "; ";
  EXPECT_TRUE(missed.empty()) << missed.size() << " of " << safety_transitions().size()
                              << " transitions not taken: " << list;
}

// Seeded random faults and commands: every transition taken is listed (checked by Flight), a
// reaction never falls without an operator command, and disarmed stays disarmed.
TEST(SafetyTransitions, RandomFaultsAndCommandsKeepTheRules) {
  const C commands[] = {C::kTakeover, C::kSemiAutonomous,      C::kAutonomous,
                        C::kHold,     C::kTerminateTrajectory, C::kReturnToTakeoff,
                        C::kLand,     C::kFailsafeLand,        C::kEscalate,
                        C::kDisarm};
  std::set<std::pair<S, S>> seen;
  for (unsigned seed = 0; seed < 20; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    Flight f;
    for (int i = 0; i < 20000; ++i) {
      if (u(rng) < 0.01) f.in.position_error_m = 3.0 * u(rng);
      if (u(rng) < 0.005) f.in.tilt_error_rad = u(rng) < 0.9 ? 0.0 : 0.5;
      if (u(rng) < 0.005) f.in.obstacle_distance_m = 5.0 * u(rng);
      if (u(rng) < 0.002) f.link_live = !f.link_live;
      if (u(rng) < 0.002) f.estimate_live = !f.estimate_live;
      if (u(rng) < 0.005) f.in.controller_switched = true;
      const bool commanded = u(rng) < 0.004;
      if (commanded) {
        f.in.command = commands[static_cast<size_t>(u(rng) * 9.999)];
        if (f.in.command == C::kDisarm && u(rng) < 0.9) f.in.command = C::kTakeover;
      }
      const S before = f.supervisor.state();
      const S after = f.step().state;
      seen.insert({before, after});
      if (before == S::kDisarmed) {
        ASSERT_EQ(after, S::kDisarmed);
      }
      const bool reacting = before >= S::kHold && before <= S::kFailsafeLanding;
      if (reacting && !commanded) {
        ASSERT_TRUE(after >= before && after != S::kOperatorControl)
            << name(before) << " -> " << name(after) << " without a command";
      }
    }
  }
  size_t reached = 0;
  for (const auto& edge : listed_transitions()) reached += seen.count(edge);
  // The walk reaches most of the graph.
  EXPECT_GE(reached, 0.8 * listed_transitions().size())
      << reached << " of " << listed_transitions().size();
}

// ---- The battery ----

TEST(Battery, RejectsBadParams) {
  BatteryParams p;
  p.capacity_wh = 0.0;
  EXPECT_THROW(Battery{p}, std::invalid_argument);
  p = {};
  p.ocv_cell_v.pop_back();
  EXPECT_THROW(Battery{p}, std::invalid_argument);
  p = {};
  p.ocv_soc[3] = p.ocv_soc[2];
  EXPECT_THROW(Battery{p}, std::invalid_argument);
  Battery b;
  EXPECT_THROW(b.step(-1.0, 0.01), std::invalid_argument);
  EXPECT_THROW(b.step(100.0, 0.0), std::invalid_argument);
  EXPECT_THROW(b.set_fault_resistance_ohm(-0.1), std::invalid_argument);
}

TEST(Battery, OpenCircuitVoltageFollowsTheCurve) {
  Battery b;
  EXPECT_NEAR(b.open_circuit_v(1.0), 6 * 4.20, 1e-12);
  EXPECT_NEAR(b.open_circuit_v(0.0), 6 * 3.27, 1e-12);
  EXPECT_NEAR(b.open_circuit_v(0.55), 6 * 3.82, 1e-12);
  EXPECT_NEAR(b.status().voltage_v, 25.2, 1e-12);
}

TEST(Battery, EnergyIsConservedAndTheTimeLeftIsRight) {
  Battery b;
  const double power_w = 900.0, dt_s = 0.01;
  const double predicted_s = [&] {
    Battery probe;
    return probe.step(power_w, dt_s).remaining_time_s;
  }();
  double t_s = 0.0, last_v = b.status().voltage_v + 1.0;
  while (!b.status().empty && t_s < 7200.0) {
    const BatteryStatus& s = b.step(power_w, dt_s);
    t_s += dt_s;
    ASSERT_LE(s.voltage_v, last_v + 1e-9);  // the voltage falls as the pack empties
    ASSERT_FALSE(s.power_limited);
    last_v = s.voltage_v;
  }
  const BatteryStatus& s = b.status();
  ASSERT_TRUE(s.empty);
  // Delivered plus dissipated is the chemical energy of a full pack.
  EXPECT_NEAR(s.energy_drawn_wh + s.energy_lost_wh, b.params().capacity_wh,
              1e-3 * b.params().capacity_wh);
  EXPECT_NEAR(s.energy_drawn_wh, power_w * t_s / 3600.0, 1e-3 * s.energy_drawn_wh);
  EXPECT_LT(s.energy_lost_wh, 0.03 * s.energy_drawn_wh);
  // At the start, the time left at the present draw foretells the flight within 5 %
  // (the current grows as the voltage falls).
  EXPECT_NEAR(predicted_s, t_s, 0.05 * t_s);
  EXPECT_GT(t_s, 15 * 60.0);
}

TEST(Battery, OverloadIsLimitedAndAFaultSags) {
  Battery b;
  const BatteryStatus& over = b.step(1e6, 0.01);
  EXPECT_TRUE(over.power_limited);
  EXPECT_NEAR(over.voltage_v, over.open_circuit_v / 2.0, 1e-9);
  Battery c;
  const BatteryStatus healthy = c.step(900.0, 0.01);
  EXPECT_NEAR(healthy.expected_voltage_v, healthy.voltage_v, 1e-12);
  c.set_fault_resistance_ohm(0.05);
  const BatteryStatus faulty = c.step(900.0, 0.01);
  EXPECT_NEAR(faulty.expected_voltage_v - faulty.voltage_v, 0.05 * faulty.current_a, 1e-9);
  EXPECT_GT(faulty.current_a, healthy.current_a);
  // The supervisor sees the sag in the step it starts.
  Flight f;
  f.in.battery = c.status();
  EXPECT_EQ(f.step().action, A::kLand);
  EXPECT_TRUE(has_cause(f.supervisor.status(), SafetyCheck::kBatterySag));
}

}  // namespace
}  // namespace dronument
