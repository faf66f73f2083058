// SPDX-License-Identifier: BSD-3-Clause
// The whole localization pipeline of the paper: global MCL, the local refinement (scan-bundle
// ICP against the visible map slab, and the vertical estimate), and the linear Kalman filter
// that fuses them at IMU rate, under a supervisor that starts, gates and resets each stage.
#pragma once

#include <deque>
#include <vector>

#include "dronument/estimation/pose_filter.hpp"
#include "dronument/mcl/global_localizer.hpp"
#include "dronument/refinement/bundle.hpp"
#include "dronument/refinement/icp2d.hpp"
#include "dronument/refinement/scan_target.hpp"
#include "dronument/refinement/vertical.hpp"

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
  double target_refresh_m = 0.5;  ///< the target is rebuilt when the sensor moved this far
  double target_cell_m = 0.02;    ///< target points are merged per square of this size
  double raster_cell_m = 0.05;    ///< pitch of the target's nearest-point raster
  double normal_radius_m = 0.15;  ///< neighbourhood of the target normals
  bool fused_feeds_navigator =
      true;  ///< the fused state (not raw MCL fixes) corrects the navigator
};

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
enum class FusedStatus { kUninitialized = 0, kGlobal = 1, kLocal = 2, kDeadReckoning = 3 };

struct LocalEstimate {
  double t_s = 0.0;
  Pose2 pose = Pose2::Zero();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  double eps_m2 = 0.0;
  int points = 0, target_points = 0, correspondences = 0, iterations = 0;
  double disagreement_m = 0.0;  ///< from the latest converged MCL estimate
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
  /// The current ICP target (map frame, horizontal) and the last reference set P (its frame)
  /// with its weights.
  const IcpTarget& target() const { return target_; }
  const std::vector<Vec2>& last_reference() const { return reference_; }
  const std::vector<double>& last_weights() const { return weights_; }

 private:
  struct Scan {
    double t_s, t_end_s;
    std::vector<float> range_m;
    double angle_min_rad, angle_increment_rad, time_increment_s;
  };
  void take_global_estimates();
  void process_scans();
  void refine(double t_end_s);
  void estimate_vertical(double t_s);
  void reset_to_global(double t_s);
  void feed_navigator();
  /// Everything that follows a motion message (IMU or odometry) at `t_s`.
  void after_motion(double t_s, const Pose4& before, bool had_odometry);
  Pose4 carried(const Pose4& pose_then, double t_then_s) const;  // to the navigator's time
  void rebuild_target(const Vec3& origin_map, const Vec3& normal_map);

  PipelineParams params_;
  GlobalLocalizer global_;
  const RayCaster& caster_;
  Points points_;  // sorted by z
  SurfacePoints surface_;
  std::vector<double> z_sorted_;
  ScanBundle bundle_;
  IcpTarget target_;
  Vec3 target_origin_ = Vec3::Constant(1e300);
  std::vector<Vec2> reference_;
  std::vector<double> weights_;
  PoseFilter filter_;
  std::deque<Scan> pending_;
  size_t global_seen_ = 0;
  double last_imu_t_ = -1e300, last_icp_t_ = -1e300, last_range_t_ = -1e300;
  double last_local_ok_t_ = -1e300, last_global_ok_t_ = -1e300, last_vertical_ok_t_ = -1e300;
  bool have_global_ = false;
  Pose4 last_global_;           // latest converged MCL estimate, carried to ...
  double last_global_t_ = 0.0;  // ... this time (its scan's end)
  Eigen::Matrix4d last_global_cov_ = Eigen::Matrix4d::Identity();
  int local_failures_ = 0, global_disagreements_ = 0;
  double last_feed_t_ = -1e300;
  float stuck_value_[2] = {-1.0f, -1.0f};
  int stuck_count_[2] = {0, 0};
  size_t trig_n_ = 0;  // beam directions of the last scan geometry
  double trig_min_ = 0.0, trig_inc_ = 0.0;
  std::vector<Vec3> beam_dir_;
  std::vector<LocalEstimate> local_;
  std::vector<VerticalEstimate> vertical_;
  std::vector<FusedEstimate> fused_;
};

}  // namespace dronument
