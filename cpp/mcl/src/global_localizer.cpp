// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/mcl/global_localizer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Mat3 rpy_matrix(const Vec3& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Vec3::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Vec3::UnitX()))
      .toRotationMatrix();
}

}  // namespace

Mat3 SensorMount::R_body_sensor() const {
  return rpy_matrix(rpy_rad);
}

GlobalLocalizer::GlobalLocalizer(const OccupancyMap& map, const GlobalLocalizerParams& params,
                                 uint64_t seed)
    : map_(map),
      params_(params),
      mcl_(map, params.mcl, seed),
      matcher_(mcl_.field(), mcl_.flight_space(), params.matcher),
      navigator_(params.inertial) {
  require(params.global_particles >= 1 && params.global_particles <= kMaxParticles,
          "global localizer: global_particles must lie in [1, " + std::to_string(kMaxParticles) +
              "] (kMaxParticles)");
  require(params.scan_beams >= 1, "global localizer: scan_beams must be at least 1");
  require(params.update_interval_s >= 0 && std::isfinite(params.update_interval_s),
          "global localizer: update_interval_s must be >= 0");
  require(params.range_weight >= 0 && params.range_median >= 1 && params.range_max_age_s > 0,
          "global localizer: need range_weight >= 0, range_median >= 1, range_max_age_s > 0");
  require(params.lidar_max_range_m > params.lidar_min_range_m &&
              params.range_max_m > params.range_min_m,
          "global localizer: sensor max ranges must exceed their min ranges");
  require(params.track_restart_s >= 0 && std::isfinite(params.track_restart_s),
          "global localizer: track_restart_s must be finite and >= 0");
  require(params.check_bundle_s >= 0 && std::isfinite(params.check_bundle_s) &&
              params.check_points >= 1 && params.check_scans >= 1 &&
              params.ambiguity_log_odds >= 0 && std::isfinite(params.ambiguity_log_odds),
          "global localizer: need check_bundle_s >= 0, check_points and check_scans >= 1, "
          "ambiguity_log_odds finite and >= 0");
  require(params.proposal_interval_s >= 0 && std::isfinite(params.proposal_interval_s) &&
              params.proposal_particles >= 0 && params.proposal_particles <= kMaxParticles,
          "global localizer: need proposal_interval_s finite and >= 0, proposal_particles in [0, " +
              std::to_string(kMaxParticles) + "]");
}

void GlobalLocalizer::set_initial_pose(const Pose4& pose, const Eigen::Vector4d& sigma,
                                       int particles) {
  require(!mcl_started_, "global localizer: set the initial pose before the first scan");
  require(pose.p.allFinite() && std::isfinite(pose.yaw) && sigma.allFinite() &&
              (sigma.array() > 0).all() && particles >= 1 && particles <= kMaxParticles,
          "global localizer: the initial pose must be finite, its sigmas positive, particles in "
          "[1, " +
              std::to_string(kMaxParticles) + "] (kMaxParticles)");
  have_initial_pose_ = true;
  initial_pose_ = pose;
  initial_sigma_ = sigma;
  initial_particles_ = particles;
}

void GlobalLocalizer::add_imu(double t_s, const Vec3& gyro_rps, const Vec3& accel_mps2) {
  require(std::isfinite(t_s) && gyro_rps.allFinite() && accel_mps2.allFinite(),
          "imu message: time and readings must be finite");
  require(t_s >= last_imu_t_, [&] {
    return "imu message: time went backwards (" + std::to_string(t_s) + " s after " +
           std::to_string(last_imu_t_) + " s)";
  });
  require(!external_odometry_,
          "imu message: this localizer is fed odometry; use IMUs or odometry, not both");
  last_imu_t_ = t_s;
  if (!navigator_.initialized()) {
    const Pose4 start = have_initial_pose_ ? initial_pose_ : Pose4{};
    navigator_.initialize(t_s, accel_mps2, start.yaw, start.p, 1.0,
                          have_initial_pose_ ? initial_sigma_[3] : M_PI);
  } else {
    navigator_.propagate(t_s, gyro_rps, accel_mps2);
  }
  const Mat3& R = navigator_.R_world_body();
  odometry_.advance(t_s, navigator_.v_world(), navigator_.yaw_rad(),
                    (R * navigator_.omega_body()).z());
  process_ready_scans();
}

void GlobalLocalizer::add_odometry(double t_s, const Pose4& odom_pose) {
  require(std::isfinite(t_s) && odom_pose.p.allFinite() && std::isfinite(odom_pose.yaw),
          "odometry message: time and pose must be finite");
  require(t_s >= last_imu_t_, [&] {
    return "odometry message: time went backwards (" + std::to_string(t_s) + " s after " +
           std::to_string(last_imu_t_) + " s)";
  });
  require(!navigator_.initialized(),
          "odometry message: this localizer is fed IMUs; use IMUs or odometry, not both");
  external_odometry_ = true;
  last_imu_t_ = t_s;
  odometry_.set(t_s, odom_pose);
  process_ready_scans();
}

void GlobalLocalizer::add_range(double t_s, bool up, double range_m) {
  require(std::isfinite(t_s), "range message: time must be finite");
  double& last = range_t_[up ? 1 : 0];
  require(t_s >= last,
          [&] { return std::string(up ? "up" : "down") + " range message: time went backwards"; });
  last = t_s;
  if (!std::isfinite(range_m) || range_m < params_.range_min_m || range_m > params_.range_max_m)
    return;
  auto& q = ranges_[up ? 1 : 0];
  q.emplace_back(t_s, range_m);
  while (int(q.size()) > params_.range_median) q.pop_front();
}

double GlobalLocalizer::filtered_range(bool up, double t_s) const {
  std::vector<double> recent;
  for (const auto& [t, r] : ranges_[up ? 1 : 0]) {
    if (t <= t_s + 1e-9 && t_s - t <= params_.range_max_age_s) recent.push_back(r);
  }
  if (recent.empty()) return kNaN;
  std::nth_element(recent.begin(), recent.begin() + recent.size() / 2, recent.end());
  return recent[recent.size() / 2];
}

int GlobalLocalizer::add_scan(double t_s, const std::vector<float>& range_m, double angle_min_rad,
                              double angle_increment_rad, double time_increment_s) {
  require(std::isfinite(t_s) && std::isfinite(angle_min_rad) &&
              std::isfinite(angle_increment_rad) && std::isfinite(time_increment_s) &&
              time_increment_s >= 0,
          "scan message: time, angles and time_increment_s must be finite (time_increment_s >= 0)");
  require(!range_m.empty(), "scan message: the scan has no beams");
  require(t_s >= last_scan_t_, [&] {
    return "scan message: time went backwards (" + std::to_string(t_s) + " s after " +
           std::to_string(last_scan_t_) + " s)";
  });
  for (float r : range_m) require(!(r < 0), "scan message: negative range");
  last_scan_t_ = t_s;
  pending_.push_back({t_s, t_s + double(range_m.size() - 1) * time_increment_s, range_m,
                      angle_min_rad, angle_increment_rad, time_increment_s});
  return process_ready_scans();
}

void GlobalLocalizer::build_beams(const Scan& scan) {
  beams_.clear();
  const Mat3 tilt = tilt_of(navigator_.R_world_body());
  const Pose4 ref_inv = odometry_.at(scan.t_end_s).inverse();
  std::vector<size_t> returns;
  for (size_t i = 0; i < scan.range_m.size(); ++i) {
    const double r = scan.range_m[i];
    if (std::isfinite(r) && r >= params_.lidar_min_range_m && r <= params_.lidar_max_range_m)
      returns.push_back(i);
  }
  const Mat3 R_bl = params_.lidar.R_body_sensor();
  const size_t want = std::min(returns.size(), size_t(params_.scan_beams));
  for (size_t k = 0; k < want; ++k) {
    const size_t i = returns[size_t((double(k) + 0.5) * double(returns.size()) / double(want))];
    const double a = scan.angle_min_rad + double(i) * scan.angle_increment_rad;
    // The body at the beam's own time, in the heading frame of the body at the scan's end.
    const Pose4 rel = ref_inv.compose(odometry_.at(scan.t_s + double(i) * scan.time_increment_s));
    const Mat3 turn = rot_z(rel.yaw);
    const Vec3 dir = turn * (tilt * (R_bl * Vec3(std::cos(a), std::sin(a), 0.0)));
    beams_.add(rel.p + turn * (tilt * params_.lidar.p_body_m), dir, scan.range_m[i]);
  }
  for (int up = 0; up < 2; ++up) {
    const double r = filtered_range(up == 1, scan.t_end_s);
    if (!std::isfinite(r) || params_.range_weight <= 0) continue;
    const SensorMount& mount = up ? params_.range_up : params_.range_down;
    const Vec3 axis = tilt * (mount.R_body_sensor() * Vec3(0, 0, up ? 1.0 : -1.0));
    beams_.add(tilt * mount.p_body_m, axis, r, float(params_.range_weight));
  }
}

int GlobalLocalizer::process_ready_scans() {
  int updates = 0;
  while (!pending_.empty() && pending_.front().t_end_s <= last_imu_t_ && ready()) {
    const Scan scan = std::move(pending_.front());
    pending_.pop_front();
    if (scan.t_end_s - last_update_t_ < params_.update_interval_s - 1e-9) continue;
    build_beams(scan);
    size_t lidar_returns = 0;
    for (size_t j = 0; j < beams_.size(); ++j) lidar_returns += beams_.weight[j] == 1.0f;
    if (lidar_returns == 0) continue;  // an empty scan carries nothing for the MCL: skipped
    double z_down = kNaN;
    const double r_down = filtered_range(false, scan.t_end_s);
    if (std::isfinite(r_down)) {
      const Mat3 tilt = tilt_of(navigator_.R_world_body());
      const Vec3 off = tilt * params_.range_down.p_body_m;
      const Vec3 axis = tilt * (params_.range_down.R_body_sensor() * Vec3(0, 0, -1.0));
      z_down = -(off.z() + r_down * axis.z());
    }
    const Pose4 odo = odometry_.at(scan.t_end_s);
    if (!mcl_started_) {
      if (have_initial_pose_) {
        mcl_.init_pose(initial_pose_, initial_sigma_, initial_particles_);
      } else {
        mcl_.init_global(params_.global_particles, z_down);
        searching_globally_ = true;
      }
      mcl_started_ = true;
    } else if (relocalize_) {
      mcl_.init_global(params_.global_particles, z_down);
      searching_globally_ = true;
      anchored_ = false;
    } else {
      mcl_.predict(last_update_odometry_.inverse().compose(odo), scan.t_end_s - last_update_t_);
    }
    relocalize_ = false;
    last_update_odometry_ = odo;
    last_update_t_ = scan.t_end_s;
    mcl_.update(beams_, z_down);
    std::vector<Hypothesis> hypotheses;
    if (params_.check_ambiguity) {
      remember_scan(scan.t_end_s, odo);
      hypotheses = judge(scan.t_end_s, odo, z_down);
    }
    const MclEstimate& e = mcl_.estimate();
    estimates_.push_back({scan.t_end_s, e, int(beams_.size()), std::move(hypotheses)});
    ++updates;
    if (e.status != MclStatus::kConverged) {
      if (e.status == MclStatus::kLost) {
        anchored_ = false;
        if (std::abs(scan.t_end_s - track_t_) <= params_.track_restart_s) {
          // The local refinement holds the pose: search around it.
          const Pose4 then = track_pose_.compose(odometry_.at(track_t_).inverse().compose(odo));
          mcl_.init_pose(then, track_sigma_, params_.mcl.search_min_particles);
          searching_globally_ = false;
          ++track_restarts_;
        } else {
          // Search the whole map again, as at the start (injection alone refills a large
          // building too slowly).
          mcl_.init_global(params_.global_particles, z_down);
          searching_globally_ = true;
        }
      }
      continue;
    }
    if (!params_.feed_back) continue;
    // The fix, carried from the scan's end to the navigator's time by the odometry.
    const Pose4 now = e.pose.compose(odo.inverse().compose(odometry_.pose()));
    // Fixes are inflated (x fix_inflation in variance): the MCL's particles move with this very
    // odometry, so its estimate is not independent of the navigator it corrects.
    correct_navigator(now, params_.fix_inflation * e.covariance.topLeftCorner<3, 3>(),
                      params_.fix_inflation * e.covariance(3, 3));
  }
  return updates;
}

void GlobalLocalizer::remember_scan(double t_s, const Pose4& odometry) {
  BundleScan scan{t_s, odometry, {}};
  for (size_t j = 0; j < beams_.size(); ++j) {
    if (beams_.weight[j] != 1.0f || !std::isfinite(beams_.range_m[j])) continue;  // lidar only
    scan.points_h.push_back(beams_.offset_h[j] + beams_.range_m[j] * beams_.dir_h[j]);
  }
  bundle_.push_back(std::move(scan));
  while (int(bundle_.size()) > params_.check_scans &&
         t_s - bundle_.front().t_s > params_.check_bundle_s)
    bundle_.pop_front();
}

std::vector<Vec3> GlobalLocalizer::bundle_points(const Pose4& odometry_now) const {
  size_t total = 0;
  for (const BundleScan& b : bundle_) total += b.points_h.size();
  const size_t want = std::min(total, size_t(params_.check_points));
  std::vector<Vec3> out;
  out.reserve(want);
  const Pose4 now_inv = odometry_now.inverse();
  size_t seen = 0, next = 0;
  for (const BundleScan& b : bundle_) {
    const Pose4 rel = now_inv.compose(b.odometry);
    const Mat3 turn = rot_z(rel.yaw);
    for (const Vec3& q : b.points_h) {
      // Endpoint k of `total` is kept when it reaches the next of `want` evenly spaced slots.
      if (out.size() < want && seen * want >= next * total) {
        out.push_back(rel.p + turn * q);
        ++next;
      }
      ++seen;
    }
  }
  return out;
}

std::vector<Hypothesis> GlobalLocalizer::judge(double t_s, const Pose4& odometry_now,
                                               double z_down_m) {
  const MclEstimate& e = mcl_.estimate();
  // A search started from a known pose (the initial one, or the held track's) has a prior that
  // rules out the twins elsewhere in the building: only a global search is checked.
  if (!searching_globally_) return {};
  if (e.status != MclStatus::kConverged) confirmed_ = false;
  if (confirmed_) return {};
  const bool claim = e.status == MclStatus::kConverged;
  const bool propose = !claim && params_.proposal_interval_s > 0 &&
                       t_s - last_proposal_t_ >= params_.proposal_interval_s;
  if (!claim && !propose) return {};
  const std::vector<Vec3> points = bundle_points(odometry_now);
  if (points.empty()) return {};
  last_proposal_t_ = t_s;
  std::vector<Hypothesis> found = matcher_.search(points, z_down_m, e.pose.p.z());
  const double gamma = params_.mcl.likelihood_exponent;
  const Eigen::Vector4d sigma(0.5 * params_.matcher.coarse_xy_m, 0.5 * params_.matcher.coarse_xy_m,
                              0.05, 0.5 * params_.matcher.coarse_yaw_rad);
  std::vector<Hypothesis> out;
  std::vector<Pose4> seeds;
  if (claim) {
    // The cluster's own pose against every other pose the scans fit as well.
    const Hypothesis own = matcher_.refine(points, e.pose);
    out.push_back(own);
    for (const Hypothesis& h : found) {
      if (matcher_.same_hypothesis(h.pose, own.pose) ||
          gamma * (h.score - own.score) < -params_.ambiguity_log_odds)
        continue;
      out.push_back(h);
      seeds.push_back(h.pose);
    }
    if (seeds.empty()) {
      confirmed_ = true;
      return out;
    }
    mcl_.mark_ambiguous();
  } else {
    // Proposals: the poses within twice the ambiguity margin of the best match.
    for (const Hypothesis& h : found) {
      if (gamma * (h.score - found.front().score) < -2.0 * params_.ambiguity_log_odds) break;
      out.push_back(h);
      seeds.push_back(h.pose);
    }
  }
  mcl_.inject(seeds, sigma, params_.proposal_particles);
  return out;
}

void GlobalLocalizer::hold_track(double t_s, const Pose4& pose, const Eigen::Vector4d& sigma) {
  require(std::isfinite(t_s) && pose.p.allFinite() && std::isfinite(pose.yaw) &&
              sigma.allFinite() && (sigma.array() > 0).all(),
          "global localizer: a held track needs a finite time and pose, positive sigmas");
  track_t_ = t_s;
  track_pose_ = pose;
  track_sigma_ = sigma;
}

void GlobalLocalizer::take_false_fix(const Vec3& dp_map) {
  require(dp_map.allFinite(), "false fix: the displacement must be finite");
  if (navigator_.initialized()) navigator_.shift(dp_map);
  if (mcl_started_ && mcl_.size() > 0) {
    Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> rows = mcl_.particles();
    rows.leftCols<3>().rowwise() += dp_map.transpose();
    mcl_.set_particles(rows);
  }
  track_pose_.p += dp_map;
  if (!estimates_.empty()) estimates_.back().mcl.pose.p += dp_map;  // the false fix itself
}

void GlobalLocalizer::correct_navigator(const Pose4& now, const Mat3& cov, double var_yaw) {
  if (external_odometry_) return;  // odometry is relative motion: there is no navigator to correct
  if (!now.p.allFinite() || !std::isfinite(now.yaw) || !cov.allFinite() || !std::isfinite(var_yaw))
    return;
  if (!anchored_ || !navigator_.correct_position(now.p, cov, 25.0)) {
    navigator_.reanchor(now.p, now.yaw, std::sqrt(cov.trace() / 3.0), std::sqrt(var_yaw));
    anchored_ = true;
  } else {
    navigator_.correct_yaw(now.yaw, var_yaw, 25.0);
  }
}

}  // namespace dronument
