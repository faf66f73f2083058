// SPDX-License-Identifier: BSD-3-Clause
// The MCL fed by sensor messages: IMUs drive inertial navigation and dead-reckoning odometry,
// lidar scans (each beam at its own time, de-skewed by the odometry) and both rangefinders
// form the observations, and a global fix re-anchors the navigator once MCL has converged.
#pragma once

#include <deque>
#include <utility>
#include <vector>

#include "dronument/estimation/inertial_navigator.hpp"
#include "dronument/estimation/odometry.hpp"
#include "dronument/mcl/mcl.hpp"
#include "dronument/mcl/scan_matcher.hpp"

namespace dronument {

/// Where a sensor sits on the body (metres) and how it is turned (roll, pitch, yaw, radians).
struct SensorMount {
  Vec3 p_body_m = Vec3::Zero();
  Vec3 rpy_rad = Vec3::Zero();
  Mat3 R_body_sensor() const;
};

struct GlobalLocalizerParams {
  MclParams mcl;
  InertialParams inertial;
  int global_particles = 100000;   ///< particles of the global initialization
  int scan_beams = 60;             ///< lidar beams per MCL update, evenly spread over the returns
  double update_interval_s = 0.1;  ///< MCL update period (a scan at most this often)
  double range_weight = 3.0;       ///< a rangefinder reading counts as this many lidar beams
  double lidar_min_range_m = 0.15, lidar_max_range_m = 25.0;
  double range_min_m = 0.05, range_max_m = 40.0;
  int range_median = 5;          ///< median filter length of the rangefinders
  double range_max_age_s = 0.1;  ///< older rangefinder readings are not used
  SensorMount lidar{Vec3(0.0, 0.0, 0.12), Vec3::Zero()};
  SensorMount range_up{Vec3(0.0, 0.0, 0.10), Vec3::Zero()};
  SensorMount range_down{Vec3(0.0, 0.0, -0.08), Vec3::Zero()};
  bool feed_back = true;       ///< converged MCL estimates correct the navigator
  double fix_inflation = 4.0;  ///< variance factor of those corrections
  /// A lost MCL restarts around the pose the local refinement held within this many seconds
  /// (see `hold_track`), not over the whole map: an unmapped occluder that spoils the fit must
  /// not send the particles to a twin of the place in a self-similar building. 0: always global.
  double track_restart_s = 1.0;
  /// Never confidently wrong: after a global start (not from a known pose), before a tight
  /// cluster is reported converged, the lidar endpoints of the last check_bundle_s, and of at
  /// least the last check_scans scans (sparse scans of a slow robot), stitched by the odometry,
  /// check_points of them, are matched over the whole map. Another pose within
  /// ambiguity_log_odds of the cluster's own (scores tempered by the MCL's likelihood exponent)
  /// makes the status kAmbiguous and seeds proposal_particles particles there; the cluster must
  /// then converge and pass again.
  bool check_ambiguity = true;
  MatcherParams matcher;
  double check_bundle_s = 2.0;
  int check_scans = 5;
  int check_points = 180;
  double ambiguity_log_odds = 3.0;
  /// While searching (or ambiguous), the same global match seeds the MCL with its best poses
  /// this often (0: never): a fix in a large building does not wait for a particle to land there.
  double proposal_interval_s = 1.0;
  int proposal_particles = 500;  ///< particles drawn around each proposed pose
};

/// One MCL update's output, map frame.
struct GlobalEstimate {
  double t_s = 0.0;
  MclEstimate mcl;
  int beams = 0;
  /// The poses of a global match made at this update (a convergence check or a proposal),
  /// best first; for a check the cluster's own refined pose comes first. Empty otherwise.
  std::vector<Hypothesis> hypotheses;
};

class GlobalLocalizer {
 public:
  /// `map` must outlive the localizer.
  GlobalLocalizer(const OccupancyMap& map, const GlobalLocalizerParams& params, uint64_t seed);

  /// Start from a known pose instead of globally (before the first scan).
  void set_initial_pose(const Pose4& pose, const Eigen::Vector4d& sigma, int particles);

  /// Mean reading of the IMUs at `t_s` (gyro rad/s, specific force m/s^2, body frame).
  void add_imu(double t_s, const Vec3& gyro_rps, const Vec3& accel_mps2);
  /// Odometry instead of IMUs, for a level vehicle (a wheeled robot, a replayed 2-D log): its
  /// pose in its own drifting frame at `t_s`. A localizer takes IMUs or odometry, not both.
  void add_odometry(double t_s, const Pose4& odom_pose);
  /// Motion is known: the navigator has started (IMUs) or odometry has arrived.
  bool ready() const { return navigator_.initialized() || external_odometry_; }
  bool external_odometry() const { return external_odometry_; }
  /// A rangefinder reading (`up` or down); NaN or out-of-range readings are invalid (skipped).
  void add_range(double t_s, bool up, double range_m);
  /// A lidar scan whose first beam is at `t_s`, beam i at t_s + i time_increment_s and angle
  /// angle_min_rad + i angle_increment_rad. Ranges: +inf no return, NaN invalid. It is used
  /// once the IMUs have reached its last beam. Returns the number of MCL updates it caused.
  int add_scan(double t_s, const std::vector<float>& range_m, double angle_min_rad,
               double angle_increment_rad, double time_increment_s);

  /// Median of the recent valid readings of a rangefinder at `t_s` (NaN when there are none).
  double filtered_range(bool up, double t_s) const;
  /// Whether converged MCL estimates correct the navigator (a local refinement may take over).
  void set_feed_back(bool on) { params_.feed_back = on; }
  /// The MCL update period from now on (a local refinement that holds the pose needs fewer).
  void set_update_interval(double interval_s) { params_.update_interval_s = interval_s; }
  /// Corrects (or, the first time and after a jump, re-anchors) the navigator with a map pose
  /// at the navigator's time, position covariance `cov` and heading variance `var_yaw`.
  void correct_navigator(const Pose4& now, const Mat3& cov, double var_yaw);
  const GlobalLocalizerParams& params() const { return params_; }

  const std::vector<GlobalEstimate>& estimates() const { return estimates_; }
  /// Hands over the estimates so far and forgets them; nothing else changes (a long flight
  /// localized a piece at a time keeps its memory bounded).
  std::vector<GlobalEstimate> take_estimates() { return std::exchange(estimates_, {}); }
  const MonteCarloLocalizer& mcl() const { return mcl_; }
  const InertialNavigator& navigator() const { return navigator_; }
  const Odometry& odometry() const { return odometry_; }
  /// The last observation given to the MCL (for inspection and benchmarks).
  const BeamSet& last_beams() const { return beams_; }
  /// The local refinement holds `pose` (map frame) at `t_s` with 1-sigma `sigma` (x, y, z, yaw).
  void hold_track(double t_s, const Pose4& pose, const Eigen::Vector4d& sigma);
  /// The local refinement no longer holds the pose (the scans do not fit the map there): a
  /// lost MCL searches the whole map.
  void release_track() { track_t_ = -1e300; }
  /// Fault drill: the navigator, the particles, a held track and the newest estimate all move
  /// by `dp_map`, as though that estimate had been a false fix; only the scans can show it.
  void take_false_fix(const Vec3& dp_map);
  /// Starts the MCL over the whole map again at its next update (the pose it tracks, or the
  /// one it searches around, no longer fits the scans), unless it already searches globally.
  void relocalize() {
    release_track();
    if (!searching_globally_) relocalize_ = true;
  }
  /// The MCL was last started over the whole map (its convergence is checked for ambiguity).
  bool searching_globally() const { return searching_globally_; }
  /// The lidar endpoints of the bundle (check_bundle_s, check_scans; check_points of them), in the
  /// heading frame of the body at the last update: what a convergence check matches.
  std::vector<Vec3> recent_points() const {
    return bundle_.empty() ? std::vector<Vec3>{} : bundle_points(bundle_.back().odometry);
  }
  const CorrelativeMatcher& matcher() const { return matcher_; }
  /// How many times a lost MCL restarted around the held track rather than globally.
  int track_restarts() const { return track_restarts_; }

 private:
  struct Scan {
    double t_s, t_end_s;
    std::vector<float> range_m;
    double angle_min_rad, angle_increment_rad, time_increment_s;
  };
  struct BundleScan {
    double t_s;
    Pose4 odometry;              // at the scan's end
    std::vector<Vec3> points_h;  // lidar endpoints, heading frame of the body at the scan's end
  };
  int process_ready_scans();
  void build_beams(const Scan& scan);
  void remember_scan(double t_s, const Pose4& odometry);
  std::vector<Vec3> bundle_points(const Pose4& odometry_now) const;
  /// Checks a claimed convergence and makes proposals while searching (check_ambiguity).
  std::vector<Hypothesis> judge(double t_s, const Pose4& odometry_now, double z_down_m);

  const OccupancyMap& map_;
  GlobalLocalizerParams params_;
  MonteCarloLocalizer mcl_;
  CorrelativeMatcher matcher_;
  InertialNavigator navigator_;
  Odometry odometry_;
  std::deque<Scan> pending_;
  std::deque<std::pair<double, double>> ranges_[2];  // (t, range), [0] down, [1] up
  BeamSet beams_;
  std::vector<GlobalEstimate> estimates_;
  double last_imu_t_ = -1e300, last_scan_t_ = -1e300, last_update_t_ = -1e300;
  double range_t_[2] = {-1e300, -1e300};
  Pose4 last_update_odometry_;
  bool mcl_started_ = false, anchored_ = false, external_odometry_ = false;
  bool have_initial_pose_ = false;
  Pose4 initial_pose_;
  Eigen::Vector4d initial_sigma_ = Eigen::Vector4d::Zero();
  int initial_particles_ = 0;
  double track_t_ = -1e300;
  Pose4 track_pose_;
  Eigen::Vector4d track_sigma_ = Eigen::Vector4d::Zero();
  int track_restarts_ = 0;
  std::deque<BundleScan> bundle_;
  bool confirmed_ = false;
  bool searching_globally_ = false;  // the MCL was last started over the whole map
  bool relocalize_ = false;          // start over the whole map at the next update
  double last_proposal_t_ = -1e300;
};

}  // namespace dronument
