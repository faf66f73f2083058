// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/pipeline/supervisor.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "dronument/core/check.hpp"

namespace dronument {

Supervisor::Supervisor(const SupervisorParams& params, const SupervisedStages& stages)
    : params_(params), stages_(stages) {
  const SupervisorParams& s = params;
  require(s.icp_interval_s >= 0 && s.global_interval_s >= 0 && s.max_eps_m2 > 0 &&
              s.max_disagreement_m > 0 && s.max_disagreement_yaw_rad > 0 && s.reset_after >= 1 &&
              s.mcl_inflation > 0 && s.mcl_gate > 0 && s.icp_gate > 0 && s.target_refresh_m >= 0 &&
              s.target_refresh_z_m >= 0 && s.target_refresh_rad >= 0 && s.target_cell_m > 0 &&
              s.raster_cell_m > 0 && s.normal_radius_m > 0 && s.fit_distance_m > 0 &&
              s.min_fit >= 0 && s.min_fit <= 1 && s.diverge_after >= 1,
          "supervisor settings: intervals and refresh distances must be >= 0, gates, factors, "
          "cells and fit_distance_m positive, reset_after and diverge_after >= 1, min_fit in "
          "[0, 1]");
}

bool Supervisor::icp_due(double t_end_s) const {
  return t_end_s - last_icp_t_ >= params_.icp_interval_s - 1e-9;
}

bool Supervisor::vertical_due(double t_s) const {
  return last_range_t_ > last_vertical_t_ &&
         t_s - last_vertical_t_ >= stages_.vertical_interval_s - 1e-9;
}

double Supervisor::mcl_interval_s() const {
  return icp_holds_ ? params_.global_interval_s : stages_.mcl_interval_s;
}

bool Supervisor::fused_feeds_navigator() const {
  return params_.fused_feeds_navigator && stages_.mcl_feeds_navigator;
}

bool Supervisor::feed_due(double t_s) const {
  return t_s - last_feed_t_ >= kFeedInterval_s - 1e-9;
}

bool Supervisor::target_due(const Vec3& sensor_map, bool target_empty,
                            const Vec3& normal_map) const {
  if (target_empty || (sensor_map - target_origin_).norm() > params_.target_refresh_m ||
      std::abs(sensor_map.z() - target_origin_.z()) > params_.target_refresh_z_m)
    return true;
  const Vec3 n = normal_map.normalized();
  return std::atan2(n.cross(target_normal_).norm(), n.dot(target_normal_)) >
         params_.target_refresh_rad;
}

IcpVerdict Supervisor::judge_icp(bool usable, double eps_m2, double disagreement_m,
                                 double disagreement_yaw_rad) const {
  if (!usable) return IcpVerdict::kInvalid;
  if (eps_m2 > params_.max_eps_m2) return IcpVerdict::kHighError;
  if (disagreement_m > params_.max_disagreement_m) return IcpVerdict::kFarFromMcl;
  if (disagreement_yaw_rad > params_.max_disagreement_yaw_rad) return IcpVerdict::kTurnedFromMcl;
  return IcpVerdict::kPassed;
}

bool Supervisor::disagrees_with_mcl(double distance_m, double yaw_rad) const {
  return distance_m > params_.max_disagreement_m || yaw_rad > params_.max_disagreement_yaw_rad;
}

SupervisorAction Supervisor::after_icp(bool accepted, double t_s, bool have_global) {
  icp_holds_ = accepted;
  if (accepted) {
    local_failures_ = 0;
    last_local_ok_t_ = t_s;
    return SupervisorAction::kContinue;
  }
  // Repeated failures reset the filter to MCL, but only when MCL sees the vehicle elsewhere:
  // too few points (on the ground, say) leave the filter on MCL fixes and dead reckoning.
  if (++local_failures_ >= params_.reset_after && have_global)
    return SupervisorAction::kCompareWithMcl;
  return SupervisorAction::kContinue;
}

bool Supervisor::fit_seen(double fit, bool confirmed) {
  if (!std::isfinite(fit)) return false;
  if (fit >= params_.min_fit || confirmed) {
    poor_fits_ = 0;
    diverged_ = false;
    return false;
  }
  if (++poor_fits_ < params_.diverge_after || diverged_) return false;
  diverged_ = true;
  return true;
}

SupervisorAction Supervisor::compare_with_mcl(double distance_m, double yaw_rad) const {
  return disagrees_with_mcl(distance_m, yaw_rad) ? SupervisorAction::kResetToGlobal
                                                 : SupervisorAction::kContinue;
}

MclUse Supervisor::use_mcl(MclStatus status) const {
  if (status == MclStatus::kConverged) return MclUse::kTake;
  return status == MclStatus::kLost ? MclUse::kForget : MclUse::kIgnore;
}

SupervisorAction Supervisor::after_mcl(bool accepted, double t_s) {
  if (accepted) {
    last_global_ok_t_ = t_s;
    global_disagreements_ = 0;
    return SupervisorAction::kContinue;
  }
  // MCL insists on another pose and the local refinement is not holding the current one.
  if (++global_disagreements_ >= params_.reset_after && t_s - last_local_ok_t_ > kLocalFresh_s)
    return SupervisorAction::kResetToGlobal;
  return SupervisorAction::kContinue;
}

void Supervisor::reset(double t_s, bool to_global) {
  if (to_global) last_global_ok_t_ = t_s;
  local_failures_ = 0;
  global_disagreements_ = 0;
  icp_holds_ = false;
  poor_fits_ = 0;
  diverged_ = false;
  target_origin_ = Vec3::Constant(1e300);
}

bool Supervisor::vertical_holds_z(double t_s) const {
  return t_s - last_vertical_ok_t_ <= kVerticalFresh_s;
}

bool Supervisor::vertical_reacquire_due(double t_s) const {
  return t_s - last_vertical_ok_t_ > stages_.reacquire_after_s;
}

void Supervisor::vertical_ran(double t_s, bool valid) {
  last_vertical_t_ = t_s;
  if (valid) last_vertical_ok_t_ = t_s;
}

void Supervisor::range_reading(double t_s, bool up, double range_m) {
  const int k = up ? 1 : 0;
  const float r = float(range_m);
  if (std::isfinite(r) && r == stuck_value_[k]) {
    ++stuck_count_[k];
  } else {
    stuck_value_[k] = std::isfinite(r) ? r : -1.0f;
    stuck_count_[k] = std::isfinite(r) ? 1 : 0;
  }
  last_range_t_ = std::max(last_range_t_, t_s);
}

bool Supervisor::range_stuck(bool up) const {
  return stuck_count_[up ? 1 : 0] >= stages_.stuck_readings;
}

FusedStatus Supervisor::fused_status(double t_s) const {
  if (diverged_) return FusedStatus::kDiverged;
  return t_s - last_local_ok_t_ <= kLocalFresh_s     ? FusedStatus::kLocal
         : t_s - last_global_ok_t_ <= kGlobalFresh_s ? FusedStatus::kGlobal
                                                     : FusedStatus::kDeadReckoning;
}

}  // namespace dronument
