// SPDX-License-Identifier: BSD-3-Clause
// The supervisor of the localization pipeline: when each stage runs, which of its results the
// Kalman filter takes, and when the filter is reset to the global (MCL) estimate. It holds no
// map and no estimate, only times and counters: it takes times, statuses, errors and
// disagreements, and returns decisions.
#pragma once

#include "dronument/core/types.hpp"
#include "dronument/mcl/mcl.hpp"

namespace dronument {

struct SupervisorParams {
  double icp_interval_s = 0.1;      ///< local refinement period
  double global_interval_s = 0.33;  ///< MCL update period while the local refinement holds
  double max_eps_m2 = 0.01;         ///< ICP mean square error gate (0.1 m rms)
  double max_disagreement_m = 0.5;  ///< MCL / ICP position disagreement gate
  double max_disagreement_yaw_rad = 0.2;
  int reset_after = 3;            ///< consecutive failures of a stage before the filter resets
  double mcl_inflation = 4.0;     ///< variance factor of MCL fixes in the filter
  double mcl_gate = 25.0;         ///< squared Mahalanobis gate of MCL fixes
  double icp_gate = 25.0;         ///< squared Mahalanobis gate of ICP fixes
  double target_refresh_m = 0.5;  ///< the target is rebuilt when the sensor moved this far, ...
  /// ... this far up or down (a third of the slab's half thickness: climbing, the slab leaves
  /// the walls' heights the scan plane meets, and near the floor what it cuts changes fast) ...
  double target_refresh_z_m = 0.1;
  /// ... or the scan plane tilted this far (rad) from the plane the slab was cut around: on a
  /// curved or sloped surface (a vault) a tilted plane meets the wall at other heights, where
  /// the surface lies elsewhere (at 5 m, 0.02 rad moves the plane by 0.1 m, a third of d_pla).
  double target_refresh_rad = 0.02;
  double target_cell_m = 0.02;    ///< target points are merged per square of this size
  double raster_cell_m = 0.05;    ///< pitch of the target's nearest-point raster
  double normal_radius_m = 0.15;  ///< neighbourhood of the target normals
  bool fused_feeds_navigator =
      true;  ///< the fused state (not raw MCL fixes) corrects the navigator
  /// Divergence: the scan bundle is laid on the map at the fused pose before each ICP run; its
  /// fit is the share of its points within fit_distance_m of the visible map. The fused state
  /// is diverged after diverge_after fits in a row below min_fit while MCL does not confirm the
  /// pose, until a fit reaches min_fit, MCL confirms the pose or the filter is reset. (A sparse
  /// map fits poorly where it missed what the lidar sees: a poor fit alone is no divergence.)
  double fit_distance_m = 0.3;
  double min_fit = 0.5;
  int diverge_after = 3;
};

/// Settings of the supervised stages that the supervisor's rules read.
struct SupervisedStages {
  double mcl_interval_s = 0.1;        ///< MCL's own update period (GlobalLocalizerParams)
  bool mcl_feeds_navigator = true;    ///< MCL may correct the navigator (GlobalLocalizerParams)
  double vertical_interval_s = 0.02;  ///< VerticalParams::interval_s
  double reacquire_after_s = 0.3;     ///< VerticalParams::reacquire_after_s
  int stuck_readings = 20;            ///< VerticalParams::stuck_readings
};

/// The fused state: not started, last corrected by MCL or by the local refinement, dead
/// reckoning since, or diverged (the scans do not fit the map at the fused pose).
enum class FusedStatus {
  kUninitialized = 0,
  kGlobal = 1,
  kLocal = 2,
  kDeadReckoning = 3,
  kDiverged = 4
};

/// What the supervisor makes of one ICP result before the filter's own gate sees it.
enum class IcpVerdict {
  kPassed = 0,        ///< to the filter (which may still reject it by its Mahalanobis gate)
  kInvalid = 1,       ///< the ICP failed, or its pose or covariance is not finite
  kHighError = 2,     ///< mean square error of the final pairs above max_eps_m2
  kFarFromMcl = 3,    ///< position farther than max_disagreement_m from the MCL estimate
  kTurnedFromMcl = 4  ///< heading farther than max_disagreement_yaw_rad from the MCL estimate
};

/// What becomes of a converged, searching or lost MCL estimate.
enum class MclUse {
  kTake = 0,    ///< converged: the new global fix, for the filter
  kIgnore = 1,  ///< still searching: the last fix stays
  kForget = 2   ///< lost: no global fix until MCL converges again
};

/// What the pipeline does next.
enum class SupervisorAction {
  kContinue = 0,
  kCompareWithMcl = 1,  ///< look where MCL sees the vehicle: a reset may follow
  kResetToGlobal = 2    ///< reset the filter to the latest converged MCL estimate
};

class Supervisor {
 public:
  /// The fused state is "local" this long after an accepted ICP fix (and ICP holds it) ...
  static constexpr double kLocalFresh_s = 0.5;
  /// ... and "global" this long after an MCL fix.
  static constexpr double kGlobalFresh_s = 1.0;
  /// The fused state corrects the navigator this often.
  static constexpr double kFeedInterval_s = 0.1;
  /// A valid vertical estimate holds z this long.
  static constexpr double kVerticalFresh_s = 2.0;

  /// Throws std::invalid_argument for negative intervals or distances, non-positive gates,
  /// factors or cells, reset_after or diverge_after < 1, or min_fit outside [0, 1].
  explicit Supervisor(const SupervisorParams& params, const SupervisedStages& stages = {});

  // Scheduling.
  /// A local refinement is due for a scan ending at `t_end_s` (icp_interval_s after the last).
  bool icp_due(double t_end_s) const;
  void icp_ran(double t_end_s) { last_icp_t_ = t_end_s; }
  /// A vertical estimate is due at `t_s`: a rangefinder reading arrived since the last one and
  /// vertical_interval_s has passed.
  bool vertical_due(double t_s) const;
  /// The MCL update period: global_interval_s while the last ICP result was accepted, MCL's own
  /// otherwise.
  double mcl_interval_s() const;
  /// The fused state, not MCL, corrects the navigator.
  bool fused_feeds_navigator() const;
  /// A correction of the navigator by the fused state is due at `t_s`.
  bool feed_due(double t_s) const;
  void fed(double t_s) { last_feed_t_ = t_s; }

  // The ICP target.
  /// The target is rebuilt when it is empty, the sensor moved target_refresh_m from where it
  /// was built (target_refresh_z_m vertically) or the scan plane's unit normal `normal_map` turned
  /// target_refresh_rad from the one it was built for (and after a reset).
  bool target_due(const Vec3& sensor_map, bool target_empty,
                  const Vec3& normal_map = Vec3::UnitZ()) const;
  void target_built(const Vec3& sensor_map, const Vec3& normal_map = Vec3::UnitZ()) {
    target_origin_ = sensor_map;
    target_normal_ = normal_map.normalized();
  }

  // Local refinement.
  /// Gates one ICP result: `usable` (converged, finite pose and covariance), its error and its
  /// disagreement with the MCL estimate carried to the scan's end (0 without one).
  IcpVerdict judge_icp(bool usable, double eps_m2, double disagreement_m,
                       double disagreement_yaw_rad) const;
  /// Whether a pose this far from the MCL estimate (metres, |radians|) disagrees with it.
  bool disagrees_with_mcl(double distance_m, double yaw_rad) const;
  /// Records an ICP result the filter took (`accepted`) or not, at `t_s`. After reset_after
  /// failures in a row, with a converged MCL estimate at hand (`have_global`), the pipeline
  /// compares the filter with MCL (kCompareWithMcl).
  SupervisorAction after_icp(bool accepted, double t_s, bool have_global);
  /// After kCompareWithMcl: the filter is reset when MCL sees the vehicle elsewhere.
  SupervisorAction compare_with_mcl(double distance_m, double yaw_rad) const;

  /// Records the fit of the scans at the fused pose (NaN: nothing to judge, no change) and
  /// whether a converged MCL estimate agrees with that pose (`confirmed`); returns true when the
  /// fused state has just diverged.
  bool fit_seen(double fit, bool confirmed = false);
  bool diverged() const { return diverged_; }

  // Global localization.
  MclUse use_mcl(MclStatus status) const;
  /// Records an MCL fix the filter took (or was initialized with) or rejected, at `t_s`.
  /// reset_after rejections in a row while the local refinement does not hold the pose
  /// (no accepted ICP fix for kLocalFresh_s): kResetToGlobal.
  SupervisorAction after_mcl(bool accepted, double t_s);
  /// Records a reset of the filter at `t_s`, to a converged MCL estimate (`to_global`) or to
  /// nothing: failure counts restart, the target is rebuilt, MCL runs at its own rate.
  void reset(double t_s, bool to_global);

  // Vertical estimate and rangefinders.
  /// The vertical estimate holds z at `t_s` (a valid one within kVerticalFresh_s): MCL fixes
  /// then correct x, y and yaw only, and a reset keeps the filter's height.
  bool vertical_holds_z(double t_s) const;
  /// No valid vertical estimate for reacquire_after_s: search for a height that fits.
  bool vertical_reacquire_due(double t_s) const;
  /// Records a vertical estimate at `t_s`, valid or not.
  void vertical_ran(double t_s, bool valid);
  /// Records a rangefinder reading; stuck_readings identical finite ones in a row mark the
  /// sensor stuck.
  void range_reading(double t_s, bool up, double range_m);
  bool range_stuck(bool up) const;

  /// The fused state's status at `t_s`: diverged while the scans do not fit, else local within
  /// kLocalFresh_s of an accepted ICP fix, else global within kGlobalFresh_s of an MCL fix, else
  /// dead reckoning.
  FusedStatus fused_status(double t_s) const;

  int icp_failures() const { return local_failures_; }
  int mcl_rejections() const { return global_disagreements_; }
  const SupervisorParams& params() const { return params_; }

 private:
  SupervisorParams params_;
  SupervisedStages stages_;
  double last_icp_t_ = -1e300, last_feed_t_ = -1e300, last_range_t_ = -1e300;
  double last_vertical_t_ = -1e300;
  double last_local_ok_t_ = -1e300, last_global_ok_t_ = -1e300, last_vertical_ok_t_ = -1e300;
  int local_failures_ = 0, global_disagreements_ = 0;
  bool icp_holds_ = false;  // the last ICP result was accepted (MCL at global_interval_s)
  int poor_fits_ = 0;       // fits below min_fit in a row
  bool diverged_ = false;
  Vec3 target_origin_ = Vec3::Constant(1e300);
  Vec3 target_normal_ = Vec3::UnitZ();
  float stuck_value_[2] = {-1.0f, -1.0f};
  int stuck_count_[2] = {0, 0};
};

}  // namespace dronument
