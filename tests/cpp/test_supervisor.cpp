// SPDX-License-Identifier: BSD-3-Clause
// The supervisor's gating and reset rules on synthetic inputs: no map, no sensors.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>

#include "dronument/pipeline/supervisor.hpp"

namespace dronument {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The defaults, spelled out so that the expectations below read against them.
SupervisorParams params() {
  SupervisorParams p;
  p.icp_interval_s = 0.1;
  p.global_interval_s = 0.33;
  p.max_eps_m2 = 0.01;
  p.max_disagreement_m = 0.5;
  p.max_disagreement_yaw_rad = 0.2;
  p.reset_after = 3;
  p.target_refresh_m = 0.5;
  p.target_refresh_z_m = 0.1;
  p.target_refresh_rad = 0.02;
  p.fused_feeds_navigator = true;
  p.fit_distance_m = 0.3;
  p.min_fit = 0.5;
  p.diverge_after = 3;
  return p;
}

SupervisedStages stages() {
  SupervisedStages s;
  s.mcl_interval_s = 0.1;
  s.mcl_feeds_navigator = true;
  s.vertical_interval_s = 0.02;
  s.reacquire_after_s = 0.3;
  s.stuck_readings = 20;
  return s;
}

TEST(Supervisor, RejectsBadSettings) {
  EXPECT_NO_THROW((Supervisor{params(), stages()}));
  SupervisorParams p = params();
  p.reset_after = 0;
  EXPECT_THROW((Supervisor{p, stages()}), std::invalid_argument);
  p = params();
  p.icp_interval_s = -0.1;
  EXPECT_THROW((Supervisor{p, stages()}), std::invalid_argument);
  p = params();
  p.max_eps_m2 = 0.0;
  EXPECT_THROW((Supervisor{p, stages()}), std::invalid_argument);
  p = params();
  p.icp_gate = kNaN;
  EXPECT_THROW((Supervisor{p, stages()}), std::invalid_argument);
  p = params();
  p.target_refresh_m = -1.0;
  EXPECT_THROW((Supervisor{p, stages()}), std::invalid_argument);
  for (double bad : {-0.1, 1.5, kNaN}) {
    p = params();
    p.min_fit = bad;
    EXPECT_THROW((Supervisor{p, stages()}), std::invalid_argument) << bad;
  }
  p = params();
  p.diverge_after = 0;
  EXPECT_THROW((Supervisor{p, stages()}), std::invalid_argument);
  p = params();
  p.fit_distance_m = 0.0;
  EXPECT_THROW((Supervisor{p, stages()}), std::invalid_argument);
}

// ---- Local refinement: the gates of one ICP result ----

TEST(SupervisorIcpGate, AcceptsAGoodResult) {
  const Supervisor s(params(), stages());
  EXPECT_EQ(s.judge_icp(true, 0.004, 0.1, 0.05), IcpVerdict::kPassed);
  EXPECT_EQ(s.judge_icp(true, 0.004, 0.0, 0.0), IcpVerdict::kPassed);  // no MCL estimate yet
  // The gates are inclusive: values at the limits pass.
  EXPECT_EQ(s.judge_icp(true, 0.01, 0.5, 0.2), IcpVerdict::kPassed);
}

TEST(SupervisorIcpGate, InvalidResultsAreNeverPassed) {
  const Supervisor s(params(), stages());
  EXPECT_EQ(s.judge_icp(false, 0.004, 0.1, 0.05), IcpVerdict::kInvalid);
  // Invalid wins over every other reason.
  EXPECT_EQ(s.judge_icp(false, 1.0, 9.0, 3.0), IcpVerdict::kInvalid);
  EXPECT_EQ(s.judge_icp(false, kNaN, 0.0, 0.0), IcpVerdict::kInvalid);
}

TEST(SupervisorIcpGate, RejectsALargeError) {
  const Supervisor s(params(), stages());
  EXPECT_EQ(s.judge_icp(true, 0.0101, 0.1, 0.05), IcpVerdict::kHighError);
  EXPECT_EQ(s.judge_icp(true, 0.5, 0.0, 0.0), IcpVerdict::kHighError);
  // The error is judged before the disagreement with MCL.
  EXPECT_EQ(s.judge_icp(true, 0.02, 2.0, 1.0), IcpVerdict::kHighError);
}

TEST(SupervisorIcpGate, RejectsAPositionFarFromMcl) {
  const Supervisor s(params(), stages());
  EXPECT_EQ(s.judge_icp(true, 0.004, 0.51, 0.05), IcpVerdict::kFarFromMcl);
  // Distance is judged before heading.
  EXPECT_EQ(s.judge_icp(true, 0.004, 0.8, 0.9), IcpVerdict::kFarFromMcl);
}

TEST(SupervisorIcpGate, RejectsAHeadingTurnedFromMcl) {
  const Supervisor s(params(), stages());
  EXPECT_EQ(s.judge_icp(true, 0.004, 0.1, 0.21), IcpVerdict::kTurnedFromMcl);
  EXPECT_EQ(s.judge_icp(true, 0.004, 0.0, 3.0), IcpVerdict::kTurnedFromMcl);
}

TEST(SupervisorIcpGate, DisagreementGateFollowsTheSettings) {
  SupervisorParams p = params();
  p.max_disagreement_m = 0.1;
  p.max_disagreement_yaw_rad = 0.02;
  p.max_eps_m2 = 0.001;
  const Supervisor s(p, stages());
  EXPECT_EQ(s.judge_icp(true, 0.004, 0.05, 0.01), IcpVerdict::kHighError);
  EXPECT_EQ(s.judge_icp(true, 0.0005, 0.2, 0.01), IcpVerdict::kFarFromMcl);
  EXPECT_EQ(s.judge_icp(true, 0.0005, 0.05, 0.03), IcpVerdict::kTurnedFromMcl);
  EXPECT_EQ(s.judge_icp(true, 0.0005, 0.05, 0.01), IcpVerdict::kPassed);
  EXPECT_TRUE(s.disagrees_with_mcl(0.11, 0.0));
  EXPECT_TRUE(s.disagrees_with_mcl(0.0, 0.021));
  EXPECT_FALSE(s.disagrees_with_mcl(0.1, 0.02));
}

// ---- Local refinement: failures in a row and the reset to MCL ----

TEST(SupervisorIcpFailures, CompareWithMclAfterResetAfterFailuresInARow) {
  Supervisor s(params(), stages());
  EXPECT_EQ(s.after_icp(false, 1.0, true), SupervisorAction::kContinue);
  EXPECT_EQ(s.after_icp(false, 1.1, true), SupervisorAction::kContinue);
  EXPECT_EQ(s.icp_failures(), 2);
  EXPECT_EQ(s.after_icp(false, 1.2, true), SupervisorAction::kCompareWithMcl);
  // MCL agrees with the filter: no reset, and every further failure asks again.
  EXPECT_EQ(s.compare_with_mcl(0.2, 0.05), SupervisorAction::kContinue);
  EXPECT_EQ(s.after_icp(false, 1.3, true), SupervisorAction::kCompareWithMcl);
  EXPECT_EQ(s.icp_failures(), 4);
}

TEST(SupervisorIcpFailures, NoComparisonWithoutAConvergedMclEstimate) {
  Supervisor s(params(), stages());
  for (int k = 0; k < 5; ++k) EXPECT_EQ(s.after_icp(false, k, false), SupervisorAction::kContinue);
  EXPECT_EQ(s.icp_failures(), 5);
  // Once MCL has converged, the count already reached asks at the next failure.
  EXPECT_EQ(s.after_icp(false, 6.0, true), SupervisorAction::kCompareWithMcl);
}

TEST(SupervisorIcpFailures, ASuccessRestartsTheCount) {
  Supervisor s(params(), stages());
  s.after_icp(false, 1.0, true);
  s.after_icp(false, 1.1, true);
  EXPECT_EQ(s.after_icp(true, 1.2, true), SupervisorAction::kContinue);
  EXPECT_EQ(s.icp_failures(), 0);
  EXPECT_EQ(s.after_icp(false, 1.3, true), SupervisorAction::kContinue);
  EXPECT_EQ(s.after_icp(false, 1.4, true), SupervisorAction::kContinue);
  EXPECT_EQ(s.after_icp(false, 1.5, true), SupervisorAction::kCompareWithMcl);
}

TEST(SupervisorIcpFailures, ResetAfterFollowsTheSettings) {
  SupervisorParams p = params();
  p.reset_after = 1;
  Supervisor s(p, stages());
  EXPECT_EQ(s.after_icp(false, 1.0, true), SupervisorAction::kCompareWithMcl);
}

TEST(SupervisorIcpFailures, ResetWhenMclSeesTheVehicleElsewhere) {
  const Supervisor s(params(), stages());
  EXPECT_EQ(s.compare_with_mcl(0.51, 0.0), SupervisorAction::kResetToGlobal);
  EXPECT_EQ(s.compare_with_mcl(0.0, 0.21), SupervisorAction::kResetToGlobal);
  EXPECT_EQ(s.compare_with_mcl(0.5, 0.2), SupervisorAction::kContinue);
  EXPECT_EQ(s.compare_with_mcl(0.1, 0.01), SupervisorAction::kContinue);
}

TEST(SupervisorIcpFailures, AResetRestartsAllCounts) {
  Supervisor s(params(), stages());
  s.after_icp(false, 1.0, true);
  s.after_icp(false, 1.1, true);
  s.after_mcl(false, 1.1);
  s.after_mcl(false, 1.2);
  s.reset(1.2, true);
  EXPECT_EQ(s.icp_failures(), 0);
  EXPECT_EQ(s.mcl_rejections(), 0);
  EXPECT_EQ(s.after_icp(false, 1.3, true), SupervisorAction::kContinue);
  EXPECT_EQ(s.after_mcl(false, 1.3), SupervisorAction::kContinue);
}

// ---- Global localization: MCL estimates and fixes ----

TEST(SupervisorMcl, TakesConvergedIgnoresSearchingForgetsLost) {
  const Supervisor s(params(), stages());
  EXPECT_EQ(s.use_mcl(MclStatus::kConverged), MclUse::kTake);
  EXPECT_EQ(s.use_mcl(MclStatus::kSearching), MclUse::kIgnore);
  EXPECT_EQ(s.use_mcl(MclStatus::kUninitialized), MclUse::kIgnore);
  EXPECT_EQ(s.use_mcl(MclStatus::kLost), MclUse::kForget);
}

TEST(SupervisorMcl, ResetAfterRejectedFixesWhileIcpDoesNotHold) {
  Supervisor s(params(), stages());
  EXPECT_EQ(s.after_mcl(false, 10.0), SupervisorAction::kContinue);
  EXPECT_EQ(s.after_mcl(false, 10.33), SupervisorAction::kContinue);
  EXPECT_EQ(s.mcl_rejections(), 2);
  EXPECT_EQ(s.after_mcl(false, 10.66), SupervisorAction::kResetToGlobal);
}

TEST(SupervisorMcl, AnAcceptedFixRestartsTheCount) {
  Supervisor s(params(), stages());
  s.after_mcl(false, 10.0);
  s.after_mcl(false, 10.1);
  EXPECT_EQ(s.after_mcl(true, 10.2), SupervisorAction::kContinue);
  EXPECT_EQ(s.mcl_rejections(), 0);
  EXPECT_EQ(s.after_mcl(false, 10.3), SupervisorAction::kContinue);
  EXPECT_EQ(s.after_mcl(false, 10.4), SupervisorAction::kContinue);
  EXPECT_EQ(s.after_mcl(false, 10.5), SupervisorAction::kResetToGlobal);
}

TEST(SupervisorMcl, AHoldingIcpOverrulesMcl) {
  Supervisor s(params(), stages());
  s.after_icp(true, 10.0, true);  // ICP fix accepted at 10.0 s
  EXPECT_EQ(s.after_mcl(false, 10.1), SupervisorAction::kContinue);
  EXPECT_EQ(s.after_mcl(false, 10.2), SupervisorAction::kContinue);
  EXPECT_EQ(s.after_mcl(false, 10.5), SupervisorAction::kContinue);  // 0.5 s: still holding
  EXPECT_EQ(s.mcl_rejections(), 3);
  // Past kLocalFresh_s the count already reached resets at the next rejection.
  EXPECT_EQ(s.after_mcl(false, 10.51), SupervisorAction::kResetToGlobal);
}

TEST(SupervisorMcl, RatesFollowTheLocalRefinement) {
  Supervisor s(params(), stages());
  EXPECT_DOUBLE_EQ(s.mcl_interval_s(), 0.1);  // MCL's own rate until ICP holds
  s.after_icp(true, 1.0, true);
  EXPECT_DOUBLE_EQ(s.mcl_interval_s(), 0.33);  // ICP holds: MCL slows down
  s.after_icp(true, 1.1, true);
  EXPECT_DOUBLE_EQ(s.mcl_interval_s(), 0.33);
  s.after_icp(false, 1.2, true);
  EXPECT_DOUBLE_EQ(s.mcl_interval_s(), 0.1);  // one failure: back to MCL's own rate
  s.after_icp(true, 1.3, true);
  s.reset(1.3, true);
  EXPECT_DOUBLE_EQ(s.mcl_interval_s(), 0.1);  // after a reset, too
}

// ---- Scheduling ----

TEST(SupervisorTiming, IcpRunsAtItsInterval) {
  Supervisor s(params(), stages());
  EXPECT_TRUE(s.icp_due(0.0));  // the first scan
  s.icp_ran(1.0);
  EXPECT_FALSE(s.icp_due(1.05));
  EXPECT_FALSE(s.icp_due(1.0999));
  EXPECT_TRUE(s.icp_due(1.1 - 5e-10));  // within the 1e-9 s tolerance
  EXPECT_TRUE(s.icp_due(1.2));
  SupervisorParams p = params();
  p.icp_interval_s = 0.0;  // every scan
  Supervisor every(p, stages());
  every.icp_ran(1.0);
  EXPECT_TRUE(every.icp_due(1.0));
}

TEST(SupervisorTiming, VerticalNeedsANewReadingAndItsInterval) {
  Supervisor s(params(), stages());
  EXPECT_FALSE(s.vertical_due(0.0));  // no rangefinder reading yet
  s.range_reading(0.01, false, 1.5);
  EXPECT_TRUE(s.vertical_due(0.01));
  s.vertical_ran(0.01, true);
  EXPECT_FALSE(s.vertical_due(0.04));  // no reading since
  s.range_reading(0.02, true, 3.0);
  EXPECT_FALSE(s.vertical_due(0.025));  // a reading, but only 0.015 s later
  EXPECT_TRUE(s.vertical_due(0.03));
}

TEST(SupervisorTiming, FusedStateFeedsTheNavigatorAtTenHertz) {
  Supervisor s(params(), stages());
  EXPECT_TRUE(s.fused_feeds_navigator());
  EXPECT_TRUE(s.feed_due(5.0));
  s.fed(5.0);
  EXPECT_FALSE(s.feed_due(5.05));
  EXPECT_TRUE(s.feed_due(5.1));
  SupervisorParams p = params();
  p.fused_feeds_navigator = false;
  EXPECT_FALSE(Supervisor(p, stages()).fused_feeds_navigator());
  SupervisedStages st = stages();
  st.mcl_feeds_navigator = false;  // nobody corrects the navigator
  EXPECT_FALSE(Supervisor(params(), st).fused_feeds_navigator());
}

// ---- The ICP target ----

TEST(SupervisorTarget, RebuiltWhenEmptyOrTheSensorMoved) {
  Supervisor s(params(), stages());
  const Vec3 a(1.0, 2.0, 1.5);
  EXPECT_TRUE(s.target_due(a, false));  // never built
  s.target_built(a);
  EXPECT_FALSE(s.target_due(a, false));
  EXPECT_TRUE(s.target_due(a, true));  // built but empty
  EXPECT_FALSE(s.target_due(a + Vec3(0.3, 0.3, 0.0), false));
  EXPECT_FALSE(s.target_due(a + Vec3(0.0, 0.0, 0.09), false));
  EXPECT_TRUE(s.target_due(a + Vec3(0.0, 0.0, 0.11), false));  // the slab left its heights
  EXPECT_TRUE(s.target_due(a + Vec3(0.0, 0.51, 0.0), false));
  EXPECT_TRUE(s.target_due(a + Vec3(0.0, 0.0, -0.6), false));  // height counts too
  s.reset(3.0, true);
  EXPECT_TRUE(s.target_due(a, false));  // a reset rebuilds it
  s.target_built(Vec3::Zero());
  EXPECT_FALSE(s.target_due(Vec3(0.5, 0.0, 0.0), false));  // exactly target_refresh_m: kept
  EXPECT_TRUE(s.target_due(Vec3(0.5000001, 0.0, 0.0), false));
}

TEST(SupervisorTarget, RebuiltWhenTheScanPlaneTilted) {
  // On a vault a tilted scan plane meets the walls at other heights: the slab must follow it.
  Supervisor s(params(), stages());
  const Vec3 a(1.0, 2.0, 11.5);
  s.target_built(a, Vec3::UnitZ());
  const double limit = s.params().target_refresh_rad;
  const auto tilted = [](double rad) { return Vec3(std::sin(rad), 0.0, std::cos(rad)); };
  EXPECT_FALSE(s.target_due(a, false, tilted(0.9 * limit)));
  EXPECT_TRUE(s.target_due(a, false, tilted(1.1 * limit)));
  EXPECT_TRUE(s.target_due(a, false, 3.0 * tilted(-1.1 * limit)));  // any length, either side
  s.target_built(a, tilted(1.1 * limit));
  EXPECT_FALSE(s.target_due(a, false, tilted(1.1 * limit)));
}

// ---- Vertical estimate and rangefinders ----

TEST(SupervisorVertical, HoldsZForTwoSecondsAfterAValidEstimate) {
  Supervisor s(params(), stages());
  EXPECT_FALSE(s.vertical_holds_z(0.0));
  s.vertical_ran(1.0, true);
  EXPECT_TRUE(s.vertical_holds_z(1.0));
  EXPECT_TRUE(s.vertical_holds_z(3.0));
  EXPECT_FALSE(s.vertical_holds_z(3.01));
  s.vertical_ran(2.5, false);  // an invalid estimate does not extend it
  EXPECT_FALSE(s.vertical_holds_z(3.01));
}

TEST(SupervisorVertical, ReacquiresAfterAStretchWithoutValidEstimates) {
  Supervisor s(params(), stages());
  EXPECT_TRUE(s.vertical_reacquire_due(0.0));  // never valid
  s.vertical_ran(1.0, true);
  EXPECT_FALSE(s.vertical_reacquire_due(1.2));
  s.vertical_ran(1.2, false);
  EXPECT_FALSE(s.vertical_reacquire_due(1.29));
  EXPECT_TRUE(s.vertical_reacquire_due(1.31));
}

TEST(SupervisorVertical, FlagsAStuckRangefinder) {
  Supervisor s(params(), stages());
  for (int k = 0; k < 19; ++k) s.range_reading(0.01 * k, false, 2.25);
  EXPECT_FALSE(s.range_stuck(false));
  s.range_reading(0.19, false, 2.25);  // the 20th identical reading
  EXPECT_TRUE(s.range_stuck(false));
  EXPECT_FALSE(s.range_stuck(true));   // the other sensor is counted apart
  s.range_reading(0.20, false, 2.26);  // a new value restarts the count
  EXPECT_FALSE(s.range_stuck(false));
  for (int k = 0; k < 25; ++k) s.range_reading(0.21 + 0.01 * k, true, 7.0);
  EXPECT_TRUE(s.range_stuck(true));
  s.range_reading(0.5, true, kNaN);  // an invalid reading restarts it too
  EXPECT_FALSE(s.range_stuck(true));
  for (int k = 0; k < 30; ++k) s.range_reading(0.6 + 0.01 * k, true, kNaN);
  EXPECT_FALSE(s.range_stuck(true));  // invalid readings are never "stuck"
}

TEST(SupervisorVertical, StuckCountFollowsTheSettings) {
  SupervisedStages st = stages();
  st.stuck_readings = 3;
  Supervisor s(params(), st);
  s.range_reading(0.0, true, 4.0);
  s.range_reading(0.01, true, 4.0);
  EXPECT_FALSE(s.range_stuck(true));
  s.range_reading(0.02, true, 4.0);
  EXPECT_TRUE(s.range_stuck(true));
}

// ---- Fused status ----

TEST(SupervisorFused, LocalThenGlobalThenDeadReckoning) {
  Supervisor s(params(), stages());
  EXPECT_EQ(s.fused_status(0.0), FusedStatus::kDeadReckoning);
  s.after_mcl(true, 1.0);
  EXPECT_EQ(s.fused_status(1.5), FusedStatus::kGlobal);
  EXPECT_EQ(s.fused_status(2.0), FusedStatus::kGlobal);
  EXPECT_EQ(s.fused_status(2.01), FusedStatus::kDeadReckoning);
  s.after_icp(true, 2.0, true);
  EXPECT_EQ(s.fused_status(2.5), FusedStatus::kLocal);
  EXPECT_EQ(s.fused_status(2.51), FusedStatus::kDeadReckoning);  // the MCL fix is old too
  s.after_icp(false, 2.6, true);                                 // a failure does not refresh it
  EXPECT_EQ(s.fused_status(2.6), FusedStatus::kDeadReckoning);
  s.reset(3.0, true);  // a reset to MCL counts as an MCL fix
  EXPECT_EQ(s.fused_status(3.5), FusedStatus::kGlobal);
  s.reset(5.0, false);  // a reset to nothing does not
  EXPECT_EQ(s.fused_status(5.0), FusedStatus::kDeadReckoning);
}

// ---- Divergence: the fit of the scans at the fused pose ----

TEST(SupervisorFused, DivergedAfterPoorFitsInARowUntilAScanFitsAgain) {
  Supervisor s(params(), stages());
  s.after_icp(true, 1.0, true);
  EXPECT_FALSE(s.fit_seen(0.2));
  EXPECT_FALSE(s.fit_seen(0.1));
  EXPECT_FALSE(s.fit_seen(kNaN));  // nothing to judge: neither counts nor breaks the run
  EXPECT_FALSE(s.diverged());
  EXPECT_EQ(s.fused_status(1.2), FusedStatus::kLocal);
  EXPECT_TRUE(s.fit_seen(0.49));  // the third in a row: diverged now ...
  EXPECT_TRUE(s.diverged());
  EXPECT_FALSE(s.fit_seen(0.0));                           // ... and only once
  EXPECT_EQ(s.fused_status(1.3), FusedStatus::kDiverged);  // over a fresh local fix
  s.after_icp(true, 1.3, true);
  EXPECT_EQ(s.fused_status(1.3), FusedStatus::kDiverged);  // an accepted ICP does not clear it
  EXPECT_FALSE(s.fit_seen(0.5));                           // a fit at min_fit does
  EXPECT_EQ(s.fused_status(1.4), FusedStatus::kLocal);
}

TEST(SupervisorFused, AGoodFitOrAResetRestartsTheCount) {
  Supervisor s(params(), stages());
  s.fit_seen(0.1);
  s.fit_seen(0.1);
  s.fit_seen(0.9);  // a good fit between: the run starts again
  EXPECT_FALSE(s.fit_seen(0.1));
  EXPECT_FALSE(s.fit_seen(0.1));
  EXPECT_TRUE(s.fit_seen(0.1));
  s.reset(2.0, true);  // a reset to MCL starts the fused state afresh
  EXPECT_FALSE(s.diverged());
  for (int k = 0; k < 5; ++k) EXPECT_FALSE(s.fit_seen(0.1, true));  // MCL confirms the pose
  EXPECT_FALSE(s.diverged());
  s.fit_seen(0.1);
  s.fit_seen(0.1);
  EXPECT_TRUE(s.fit_seen(0.1));
  EXPECT_FALSE(s.fit_seen(0.1, true));  // a confirmation clears a divergence
  EXPECT_FALSE(s.diverged());
  EXPECT_EQ(s.fused_status(2.5), FusedStatus::kGlobal);
  SupervisorParams p = params();
  p.diverge_after = 1;
  Supervisor t(p, stages());
  EXPECT_TRUE(t.fit_seen(0.3));
}

}  // namespace
}  // namespace dronument
