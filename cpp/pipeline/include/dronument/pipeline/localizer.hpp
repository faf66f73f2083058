// SPDX-License-Identifier: BSD-3-Clause
// The whole localization pipeline of the paper: global MCL, the local refinement (scan-bundle
// ICP against the visible map slab, and the vertical estimate), and the linear Kalman filter
// that fuses them at IMU rate, under a supervisor that starts, gates and resets each stage.
#pragma once

#include <deque>
#include <limits>
#include <vector>

#include "dronument/estimation/pose_filter.hpp"
#include "dronument/mcl/global_localizer.hpp"
#include "dronument/pipeline/supervisor.hpp"
#include "dronument/refinement/bundle.hpp"
#include "dronument/refinement/icp2d.hpp"
#include "dronument/refinement/scan_target.hpp"
#include "dronument/refinement/vertical.hpp"

namespace dronument {

struct PipelineParams {
  GlobalLocalizerParams global;
  BundleParams bundle;
  TargetParams target;
  IcpParams icp;
  VerticalParams vertical;
  PoseFilterParams fusion;
  SupervisorParams supervisor;
};

enum class LocalStatus { kWaiting = 0, kOk = 1, kInvalid = 2, kRejected = 3, kReset = 4 };

struct LocalEstimate {
  double t_s = 0.0;
  Pose2 pose = Pose2::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  double eps_m2 = 0.0;
  int points = 0, target_points = 0, correspondences = 0, iterations = 0;
  double disagreement_m = 0.0;  ///< from the latest converged MCL estimate
  /// Share of the bundle's points within fit_distance_m of the visible map at the fused pose,
  /// before the ICP (NaN without points or target).
  double fit = std::numeric_limits<double>::quiet_NaN();
  LocalStatus status = LocalStatus::kWaiting;
  IcpStatus icp_status = IcpStatus::kTooFewPoints;
};

struct VerticalEstimate {
  double t_s = 0.0;
  double z_m = 0.0;
  VerticalStatus status = VerticalStatus::kPropagated;
  bool obstacle_below = false;
  bool down_stuck = false, up_stuck = false;
};

struct FusedEstimate {
  double t_s = 0.0;
  Pose4 pose;
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Identity();
  FusedStatus status = FusedStatus::kUninitialized;
};

/// The estimates of every stage over a stretch of the flight (see Localizer::drain).
struct PipelineEstimates {
  std::vector<GlobalEstimate> global;
  std::vector<LocalEstimate> local;
  std::vector<VerticalEstimate> vertical;
  std::vector<FusedEstimate> fused;
};

class Localizer {
 public:
  /// `map` must outlive the localizer; `points_map` are the map's survey points (the ICP target).
  Localizer(const OccupancyMap& map, const PointsRef& points_map, const PipelineParams& params,
            uint64_t seed);

  /// Start from a known pose instead of globally (before the first scan).
  void set_initial_pose(const Pose4& pose, const Eigen::Vector4d& sigma, int particles);
  void add_imu(double t_s, const Vec3& gyro_rps, const Vec3& accel_mps2);
  /// Odometry instead of IMUs (see GlobalLocalizer::add_odometry).
  void add_odometry(double t_s, const Pose4& odom_pose);
  void add_range(double t_s, bool up, double range_m);
  void add_scan(double t_s, const std::vector<float>& range_m, double angle_min_rad,
                double angle_increment_rad, double time_increment_s);

  const GlobalLocalizer& global() const { return global_; }
  const std::vector<LocalEstimate>& local() const { return local_; }
  const std::vector<VerticalEstimate>& vertical() const { return vertical_; }
  const std::vector<FusedEstimate>& fused() const { return fused_; }
  /// Hands over every stage's estimates so far and forgets them. The localizer's state is
  /// untouched: the estimates that follow are those it would give without the drain, and a
  /// flight drained piece by piece runs in bounded memory however long it is.
  PipelineEstimates drain();
  /// The current ICP target (map frame, horizontal) and the last reference set P (its frame)
  /// with its weights.
  const IcpTarget& target() const { return target_; }
  const std::vector<Vec2>& last_reference() const { return reference_; }
  const std::vector<double>& last_weights() const { return weights_; }
  /// The gating and reset rules and their state (times, failure counts).
  const Supervisor& supervisor() const { return supervisor_; }
  /// Fault drill: every stage (the fused filter, the navigator, the MCL particles, each stage's
  /// newest estimate) moves by `dp_map` at once, a false relocalization taken by all of them.
  /// Only the scans can show it.
  void take_false_fix(const Vec3& dp_map);

 private:
  struct Scan {
    double t_s, t_end_s;
    std::vector<float> range_m;
    double angle_min_rad, angle_increment_rad, time_increment_s;
  };
  /// The rangefinders' offsets from the body origin and their unit axes, levelled and turned to
  /// the fused heading (map frame).
  struct RangeGeometry {
    Vec3 offset_down, axis_down, offset_up, axis_up;
  };

  // Motion and the fused state.
  /// Everything that follows a motion message (IMU or odometry) at `t_s`.
  void after_motion(double t_s, const Pose4& before, bool had_odometry);
  void drop_non_finite_state();
  void feed_navigator();
  void publish_fused(double t_s);
  Pose4 carried(const Pose4& pose_then, double t_then_s) const;  // to the navigator's time

  // Global localization.
  void take_global_estimates();
  void take_global(const GlobalEstimate& e);
  bool correct_with_global(const Pose4& now, const Eigen::Matrix4d& R);
  void reset_to_global(double t_s);

  // Local refinement.
  void process_scans();
  void update_beam_directions(const Scan& scan);
  std::vector<Vec3> deskew(const Scan& scan, const std::vector<int>& returns,
                           std::vector<float>& ranges);
  void refine(double t_end_s);
  void update_target(const Pose4& guess);
  void rebuild_target(const Vec3& origin_map, const Vec3& normal_map);
  IcpResult align_bundle(const Pose4& odo_end, const Pose4& guess, LocalEstimate& le);
  /// The share of the reference set within fit_distance_m of the target at `guess`.
  double scan_fit(const Pose4& guess) const;
  /// Divergence: a poor fit releases the held track; diverge_after of them in a row end the
  /// track's claim to an unbroken known start.
  void judge_fit(double fit);
  LocalStatus gate_icp(const IcpResult& res, const Pose4& guess, double t_end_s, double disagree_m,
                       double disagree_yaw);
  void conclude_icp(LocalEstimate& le);

  // Vertical estimate.
  void estimate_vertical(double t_s);
  RangeGeometry range_geometry() const;
  VerticalResult reacquire_z(const RangeGeometry& g, double r_down, double r_up,
                             const VerticalResult& fallback) const;

  PipelineParams params_;
  GlobalLocalizer global_;
  const RayCaster& caster_;
  Points points_;  // sorted by z
  SurfacePoints surface_;
  std::vector<double> z_sorted_;
  ScanBundle bundle_;
  IcpTarget target_;
  std::vector<Vec2> reference_;
  std::vector<double> weights_;
  PoseFilter filter_;
  Supervisor supervisor_;  // after the stages: its settings are checked after theirs
  std::deque<Scan> pending_;
  size_t global_seen_ = 0;
  size_t local_count_ = 0;  // local estimates since the start, drained ones included
  double last_imu_t_ = -1e300;
  bool have_global_ = false;
  /// The track runs unbroken from a known start (set_initial_pose, no reset since): only such a
  /// track is held for a lost MCL to restart around. A track from a global search may be a twin.
  bool track_from_known_start_ = false;
  Pose4 last_global_;           // latest converged MCL estimate, carried to ...
  double last_global_t_ = 0.0;  // ... this time (its scan's end)
  Eigen::Matrix4d last_global_cov_ = Eigen::Matrix4d::Identity();
  size_t trig_n_ = 0;  // beam directions of the last scan geometry
  double trig_min_ = 0.0, trig_inc_ = 0.0;
  std::vector<Vec3> beam_dir_;
  std::vector<LocalEstimate> local_;
  std::vector<VerticalEstimate> vertical_;
  std::vector<FusedEstimate> fused_;
};

}  // namespace dronument
