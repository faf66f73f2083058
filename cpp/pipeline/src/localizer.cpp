// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/pipeline/localizer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

SupervisedStages supervised_stages(const PipelineParams& p) {
  SupervisedStages s;
  s.mcl_interval_s = p.global.update_interval_s;
  s.mcl_feeds_navigator = p.global.feed_back;
  s.vertical_interval_s = p.vertical.interval_s;
  s.reacquire_after_s = p.vertical.reacquire_after_s;
  s.stuck_readings = p.vertical.stuck_readings;
  return s;
}

}  // namespace

Localizer::Localizer(const OccupancyMap& map, const PointsRef& points_map,
                     const PipelineParams& params, uint64_t seed)
    : params_(params),
      global_(map, params.global, seed),
      caster_(map.ray_caster()),
      bundle_(params.bundle),
      filter_(params.fusion),
      supervisor_(params.supervisor, supervised_stages(params)) {
  require(
      params.vertical.obstacle_gate_m > 0 && params.vertical.gate_m > 0 &&
          params.vertical.sigma_m > 0 && params.vertical.stuck_readings >= 2 &&
          params.vertical.max_range_m > 0,
      "vertical settings: gates, sigma_m and max_range_m must be positive, stuck_readings >= 2");
  require(points_map.rows() >= 3,
          "localizer: the map needs survey points for the local refinement (got " +
              std::to_string(points_map.rows()) + ")");
  require_finite(points_map, "map points");
  // Map points sorted by height: a target's slab is then one contiguous block.
  std::vector<Eigen::Index> order(size_t(points_map.rows()));
  std::iota(order.begin(), order.end(), Eigen::Index(0));
  std::sort(order.begin(), order.end(),
            [&](Eigen::Index a, Eigen::Index b) { return points_map(a, 2) < points_map(b, 2); });
  points_.resize(points_map.rows(), 3);
  z_sorted_.resize(order.size());
  for (size_t k = 0; k < order.size(); ++k) {
    points_.row(Eigen::Index(k)) = points_map.row(order[k]);
    z_sorted_[k] = points_map(order[k], 2);
  }
  surface_ = SurfacePoints(points_map, map.resolution_m());
}

void Localizer::set_initial_pose(const Pose4& pose, const Eigen::Vector4d& sigma, int particles) {
  global_.set_initial_pose(pose, sigma, particles);
  track_from_known_start_ = true;
}

Pose4 Localizer::carried(const Pose4& pose_then, double t_then_s) const {
  const Odometry& odo = global_.odometry();
  return pose_then.compose(odo.at(t_then_s).inverse().compose(odo.pose()));
}

// ---- Sensor messages ----

void Localizer::add_imu(double t_s, const Vec3& gyro_rps, const Vec3& accel_mps2) {
  const Pose4 before = global_.odometry().pose();
  const bool had_odometry = !global_.odometry().empty();
  global_.add_imu(t_s, gyro_rps, accel_mps2);
  after_motion(t_s, before, had_odometry);
}

void Localizer::add_odometry(double t_s, const Pose4& odom_pose) {
  const Pose4 before = global_.odometry().pose();
  const bool had_odometry = !global_.odometry().empty();
  global_.add_odometry(t_s, odom_pose);
  after_motion(t_s, before, had_odometry);
}

void Localizer::add_range(double t_s, bool up, double range_m) {
  global_.add_range(t_s, up, range_m);
  supervisor_.range_reading(t_s, up, range_m);
}

void Localizer::add_scan(double t_s, const std::vector<float>& range_m, double angle_min_rad,
                         double angle_increment_rad, double time_increment_s) {
  global_.add_scan(t_s, range_m, angle_min_rad, angle_increment_rad,
                   time_increment_s);  // checks the message
  pending_.push_back({t_s, t_s + double(range_m.size() - 1) * time_increment_s, range_m,
                      angle_min_rad, angle_increment_rad, time_increment_s});
  take_global_estimates();
  process_scans();
}

PipelineEstimates Localizer::drain() {
  PipelineEstimates out;
  out.global = global_.take_estimates();  // every one already taken (global_seen_ == size)
  global_seen_ = 0;
  out.local = std::exchange(local_, {});
  out.vertical = std::exchange(vertical_, {});
  out.fused = std::exchange(fused_, {});
  return out;
}

// ---- The filter at IMU rate ----

void Localizer::after_motion(double t_s, const Pose4& before, bool had_odometry) {
  last_imu_t_ = t_s;
  if (filter_.initialized() && had_odometry)
    filter_.predict(t_s, before.inverse().compose(global_.odometry().pose()));
  take_global_estimates();
  process_scans();
  if (supervisor_.vertical_due(t_s)) estimate_vertical(t_s);
  drop_non_finite_state();
  if (!filter_.initialized()) return;
  feed_navigator();
  publish_fused(t_s);
}

void Localizer::drop_non_finite_state() {
  if (filter_.initialized() &&
      (!filter_.pose().p.allFinite() || !std::isfinite(filter_.pose().yaw) ||
       !filter_.covariance().allFinite())) {
    filter_.reset();  // never hand out a non-finite state: wait for the next global fix
    track_from_known_start_ = false;
  }
}

void Localizer::feed_navigator() {
  // The fused state (its z held by the rangefinders) corrects the navigator instead of raw MCL
  // fixes, at 10 Hz.
  if (!supervisor_.fused_feeds_navigator()) return;
  global_.set_feed_back(false);
  if (!supervisor_.feed_due(last_imu_t_)) return;
  supervisor_.fed(last_imu_t_);
  const double k = params_.global.fix_inflation;
  global_.correct_navigator(filter_.pose(), k * filter_.covariance().topLeftCorner<3, 3>(),
                            k * filter_.covariance()(3, 3));
}

void Localizer::publish_fused(double t_s) {
  FusedEstimate f;
  f.t_s = t_s;
  f.pose = filter_.pose();
  f.covariance = filter_.covariance();
  f.status = supervisor_.fused_status(t_s);
  fused_.push_back(f);
}

// ---- Global localization: MCL fixes ----

void Localizer::take_global_estimates() {
  const auto& all = global_.estimates();
  for (; global_seen_ < all.size(); ++global_seen_) take_global(all[global_seen_]);
}

void Localizer::take_global(const GlobalEstimate& e) {
  switch (supervisor_.use_mcl(e.mcl.status)) {
    case MclUse::kForget:
      have_global_ = false;
      return;
    case MclUse::kIgnore:
      return;
    case MclUse::kTake:
      break;
  }
  have_global_ = true;
  last_global_ = e.mcl.pose;
  last_global_t_ = e.t_s;
  last_global_cov_ = e.mcl.covariance;
  const Pose4 now = carried(e.mcl.pose, e.t_s);
  const Eigen::Matrix4d R = params_.supervisor.mcl_inflation * e.mcl.covariance;
  if (!filter_.initialized()) {
    filter_.init(last_imu_t_, now, R);
    supervisor_.after_mcl(true, last_imu_t_);
    return;
  }
  const bool accepted = correct_with_global(now, R);
  if (supervisor_.after_mcl(accepted, last_imu_t_) == SupervisorAction::kResetToGlobal)
    reset_to_global(last_imu_t_);
}

bool Localizer::correct_with_global(const Pose4& now, const Eigen::Matrix4d& R) {
  // The vertical estimate holds z; MCL's z (which a person under the vehicle biases) is used
  // only while the vertical estimate is missing.
  if (!supervisor_.vertical_holds_z(last_imu_t_))
    return filter_.update_pose(now, R, params_.supervisor.mcl_gate);
  Eigen::Matrix3d R3;
  const int idx[3] = {0, 1, 3};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) R3(a, b) = R(idx[a], idx[b]);
  return filter_.update_planar(Eigen::Vector3d(now.p.x(), now.p.y(), now.yaw), R3,
                               params_.supervisor.mcl_gate);
}

void Localizer::take_false_fix(const Vec3& dp_map) {
  global_.take_false_fix(dp_map);  // checks dp_map before anything moves
  if (filter_.initialized()) {
    Pose4 pose = filter_.pose();
    pose.p += dp_map;
    filter_.init(filter_.t_s(), pose, filter_.covariance());
  }
  last_global_.p += dp_map;
  // The newest estimate of each stage is the false fix.
  if (!local_.empty()) local_.back().pose.head<2>() += dp_map.head<2>();
  if (!fused_.empty()) fused_.back().pose.p += dp_map;
}

void Localizer::reset_to_global(double t_s) {
  track_from_known_start_ = false;
  if (have_global_) {
    Pose4 pose = carried(last_global_, last_global_t_);
    Eigen::Matrix4d cov = params_.supervisor.mcl_inflation * last_global_cov_;
    if (filter_.initialized() && supervisor_.vertical_holds_z(t_s) && !supervisor_.diverged()) {
      // The rangefinders hold the height: keep it (not from a diverged state: the height it
      // held may be that of another floor).
      pose.p.z() = filter_.pose().p.z();
      cov.row(2).setZero();
      cov.col(2).setZero();
      cov(2, 2) = filter_.covariance()(2, 2);
    }
    filter_.init(t_s, pose, cov);
  } else {
    filter_.reset();
  }
  supervisor_.reset(t_s, have_global_);
  global_.set_feed_back(params_.global.feed_back);
  global_.set_update_interval(supervisor_.mcl_interval_s());
}

// ---- Local refinement: scan bundle and ICP ----

void Localizer::process_scans() {
  while (!pending_.empty() && pending_.front().t_end_s <= last_imu_t_ && global_.ready()) {
    const Scan scan = std::move(pending_.front());
    pending_.pop_front();
    const std::vector<int> returns = scan_returns(scan.range_m, params_.bundle);
    std::vector<float> ranges;
    std::vector<Vec3> points = deskew(scan, returns, ranges);
    bundle_.add(std::move(points), std::move(ranges));
    if (supervisor_.icp_due(scan.t_end_s)) refine(scan.t_end_s);
  }
}

void Localizer::update_beam_directions(const Scan& scan) {
  if (trig_n_ == scan.range_m.size() && trig_min_ == scan.angle_min_rad &&
      trig_inc_ == scan.angle_increment_rad)
    return;
  trig_n_ = scan.range_m.size();
  trig_min_ = scan.angle_min_rad;
  trig_inc_ = scan.angle_increment_rad;
  beam_dir_.resize(trig_n_);
  for (size_t i = 0; i < trig_n_; ++i) {
    const double a = trig_min_ + double(i) * trig_inc_;
    beam_dir_[i] = Vec3(std::cos(a), std::sin(a), 0.0);
  }
}

std::vector<Vec3> Localizer::deskew(const Scan& scan, const std::vector<int>& returns,
                                    std::vector<float>& ranges) {
  const GlobalLocalizerParams& g = global_.params();
  const Mat3 tilt = tilt_of(global_.navigator().R_world_body());
  const Odometry& odo = global_.odometry();
  // The body moves little within a revolution: each beam's pose is interpolated between the
  // scan's first and last beam.
  const Pose4 first = odo.at(scan.t_s);
  const Pose4 across = first.inverse().compose(odo.at(scan.t_end_s));
  const double span = scan.t_end_s - scan.t_s;
  const double c0 = std::cos(first.yaw), s0 = std::sin(first.yaw);
  update_beam_directions(scan);
  const Mat3 M = tilt * g.lidar.R_body_sensor();
  const Vec3 offset = tilt * g.lidar.p_body_m;
  std::vector<Vec3> points;
  points.reserve(returns.size());
  ranges.reserve(returns.size());
  for (int i : returns) {
    const double r = scan.range_m[size_t(i)];
    const Vec3 levelled = offset + M * (r * beam_dir_[size_t(i)]);
    const double f = span > 0 ? (double(i) * scan.time_increment_s) / span : 0.0;
    // The turn within a revolution is small (a few degrees at most): third-order sine, cosine.
    const double th = f * across.yaw, c = 1.0 - 0.5 * th * th, sn = th - th * th * th / 6.0;
    const Vec3 q = f * across.p + Vec3(c * levelled.x() - sn * levelled.y(),
                                       sn * levelled.x() + c * levelled.y(), levelled.z());
    points.push_back(first.p + Vec3(c0 * q.x() - s0 * q.y(), s0 * q.x() + c0 * q.y(), q.z()));
    ranges.push_back(float(r));
  }
  return points;
}

void Localizer::refine(double t_end_s) {
  supervisor_.icp_ran(t_end_s);
  LocalEstimate le;
  le.t_s = t_end_s;
  if (!filter_.initialized()) {
    le.status = LocalStatus::kWaiting;
    local_.push_back(le);
    ++local_count_;
    return;
  }
  const Odometry& odo = global_.odometry();
  const Pose4 odo_end = odo.at(t_end_s);
  // The fused state carried back to the scan's end: the initial guess.
  const Pose4 guess = filter_.pose().compose(odo.pose().inverse().compose(odo_end));
  update_target(guess);
  const IcpResult res = align_bundle(odo_end, guess, le);
  le.fit = scan_fit(guess);
  judge_fit(le.fit);
  // The latest converged MCL estimate at the scan's end, against the ICP's pose.
  double disagree_yaw = 0.0;
  if (have_global_) {
    const Pose4 mcl_then = last_global_.compose(odo.at(last_global_t_).inverse().compose(odo_end));
    le.disagreement_m = (mcl_then.p.head<2>() - res.pose.head<2>()).norm();
    disagree_yaw = std::abs(wrap_angle(mcl_then.yaw - res.pose.z()));
  }
  le.status = gate_icp(res, guess, t_end_s, le.disagreement_m, disagree_yaw);
  conclude_icp(le);
  local_.push_back(le);
  ++local_count_;
}

void Localizer::update_target(const Pose4& guess) {
  const GlobalLocalizerParams& g = global_.params();
  const Mat3 tilt = tilt_of(global_.navigator().R_world_body());
  const Mat3 turn = rot_z(guess.yaw);
  const Vec3 origin = guess.p + turn * (tilt * g.lidar.p_body_m);
  const Vec3 normal = turn * (tilt * (g.lidar.R_body_sensor() * Vec3::UnitZ()));
  if (supervisor_.target_due(origin, target_.empty(), normal)) rebuild_target(origin, normal);
}

void Localizer::rebuild_target(const Vec3& origin_map, const Vec3& normal_map) {
  const TargetParams& tp = params_.target;
  const double nz = std::max(std::abs(normal_map.z()), 0.2);
  const double nxy = normal_map.head<2>().norm();
  const double dz = (tp.d_pla_m + nxy * tp.max_range_m) / nz;
  const auto lo = std::lower_bound(z_sorted_.begin(), z_sorted_.end(), origin_map.z() - dz);
  const auto hi = std::upper_bound(z_sorted_.begin(), z_sorted_.end(), origin_map.z() + dz);
  const Eigen::Index first = Eigen::Index(lo - z_sorted_.begin()), count = Eigen::Index(hi - lo);
  std::vector<Eigen::Vector3d> seen;
  if (count > 0) {
    const auto block = points_.middleRows(first, count);
    const IndexVector index = visible_target(block, origin_map, normal_map, tp);
    seen.reserve(size_t(index.size()));
    for (Eigen::Index k = 0; k < index.size(); ++k) seen.push_back(block.row(index[k]).transpose());
  }
  const SupervisorParams& s = params_.supervisor;
  target_ = IcpTarget(project_dedup(seen, s.target_cell_m), s.raster_cell_m, s.normal_radius_m,
                      params_.icp.max_correspondence_m);
  supervisor_.target_built(origin_map, normal_map);
}

double Localizer::scan_fit(const Pose4& guess) const {
  if (reference_.empty() || target_.empty()) return kNaN;
  const double c = std::cos(guess.yaw), s = std::sin(guess.yaw);
  const double reach = params_.supervisor.fit_distance_m;
  size_t near = 0;
  for (const Vec2& q : reference_) {
    const Vec2 p(guess.p.x() + c * q.x() - s * q.y(), guess.p.y() + s * q.x() + c * q.y());
    double d2 = 0.0;
    near += target_.nearest(p, reach, d2) >= 0;
  }
  return double(near) / double(reference_.size());
}

void Localizer::judge_fit(double fit) {
  if (std::isfinite(fit) && fit < params_.supervisor.min_fit) global_.release_track();
  const bool converged = global_.mcl().estimate().status == MclStatus::kConverged;
  bool agrees = false;
  if (have_global_ && converged) {
    const Pose4 mcl_now = carried(last_global_, last_global_t_);
    agrees =
        !supervisor_.disagrees_with_mcl((mcl_now.p.head<2>() - filter_.pose().p.head<2>()).norm(),
                                        std::abs(wrap_angle(mcl_now.yaw - filter_.pose().yaw)));
  }
  if (!supervisor_.fit_seen(fit, agrees)) return;
  // Diverged: the track is no claim to a known start any more, and an MCL that searches
  // around the fused pose starts over the whole map (one that sees the vehicle elsewhere
  // resets the filter by the usual rules).
  track_from_known_start_ = false;
  if (!converged) global_.relocalize();
}

IcpResult Localizer::align_bundle(const Pose4& odo_end, const Pose4& guess, LocalEstimate& le) {
  bundle_.reference(odo_end, reference_, weights_);
  le.points = int(reference_.size());
  le.target_points = int(target_.size());
  IcpParams ip = params_.icp;
  ip.seed = params_.icp.seed + local_count_;
  const IcpResult res =
      icp2d(reference_, target_, Pose2(guess.p.x(), guess.p.y(), guess.yaw), ip, &weights_);
  le.pose = res.pose;
  le.covariance = res.covariance;
  le.eps_m2 = std::isfinite(res.eps_m2) ? res.eps_m2 : 0.0;
  le.correspondences = res.correspondences;
  le.iterations = res.iterations;
  le.icp_status = res.status;
  return res;
}

LocalStatus Localizer::gate_icp(const IcpResult& res, const Pose4& guess, double t_end_s,
                                double disagree_m, double disagree_yaw) {
  const bool usable = res.valid() && res.pose.allFinite() && res.covariance.allFinite();
  switch (supervisor_.judge_icp(usable, res.eps_m2, disagree_m, disagree_yaw)) {
    case IcpVerdict::kPassed:
      break;
    case IcpVerdict::kInvalid:
      return LocalStatus::kInvalid;
    default:  // too large an error, or MCL sees the vehicle elsewhere
      return LocalStatus::kRejected;
  }
  // The filter's own gate, on the ICP pose carried to the navigator's time.
  const Pose4 now =
      carried(Pose4{Vec3(res.pose.x(), res.pose.y(), guess.p.z()), res.pose.z()}, t_end_s);
  return filter_.update_planar(Eigen::Vector3d(now.p.x(), now.p.y(), now.yaw), res.covariance,
                               params_.supervisor.icp_gate)
             ? LocalStatus::kOk
             : LocalStatus::kRejected;
}

void Localizer::conclude_icp(LocalEstimate& le) {
  const bool fits = !(le.fit < params_.supervisor.min_fit);  // NaN: nothing against it
  if (le.status == LocalStatus::kOk && track_from_known_start_ && fits) {
    // A restart spread that covers the filter's uncertainty with room for the ICP's own errors.
    const Eigen::Vector4d sd = filter_.covariance().diagonal().cwiseMax(0.0).cwiseSqrt();
    const Eigen::Vector4d floor(0.3, 0.3, 0.3, 0.1);
    global_.hold_track(last_imu_t_, filter_.pose(), (3.0 * sd).cwiseMax(floor));
  }
  const SupervisorAction next =
      supervisor_.after_icp(le.status == LocalStatus::kOk, last_imu_t_, have_global_);
  global_.set_update_interval(supervisor_.mcl_interval_s());
  if (next != SupervisorAction::kCompareWithMcl) return;
  const Pose4 mcl_now = carried(last_global_, last_global_t_);
  const double distance = (mcl_now.p.head<2>() - filter_.pose().p.head<2>()).norm();
  const double turn = std::abs(wrap_angle(mcl_now.yaw - filter_.pose().yaw));
  if (supervisor_.compare_with_mcl(distance, turn) == SupervisorAction::kResetToGlobal) {
    reset_to_global(last_imu_t_);
    le.status = LocalStatus::kReset;
  }
}

// ---- Vertical estimate ----

Localizer::RangeGeometry Localizer::range_geometry() const {
  const GlobalLocalizerParams& g = global_.params();
  const Mat3 tilt = tilt_of(global_.navigator().R_world_body());
  const Mat3 turn = rot_z(filter_.pose().yaw);
  RangeGeometry out;
  out.offset_down = turn * (tilt * g.range_down.p_body_m);
  out.offset_up = turn * (tilt * g.range_up.p_body_m);
  out.axis_down = turn * (tilt * (g.range_down.R_body_sensor() * Vec3(0, 0, -1.0)));
  out.axis_up = turn * (tilt * (g.range_up.R_body_sensor() * Vec3(0, 0, 1.0)));
  return out;
}

void Localizer::estimate_vertical(double t_s) {
  if (!filter_.initialized()) return;
  const VerticalParams& vp = params_.vertical;
  VerticalEstimate ve;
  ve.t_s = t_s;
  ve.down_stuck = supervisor_.range_stuck(false);
  ve.up_stuck = supervisor_.range_stuck(true);
  const double r_down = ve.down_stuck ? kNaN : global_.filtered_range(false, t_s);
  const double r_up = ve.up_stuck ? kNaN : global_.filtered_range(true, t_s);
  const RangeGeometry g = range_geometry();
  // The gate widens with the filter's own height uncertainty (after a stretch without readings).
  VerticalParams gated = vp;
  gated.gate_m = std::clamp(3.0 * std::sqrt(std::max(filter_.covariance()(2, 2), 0.0)), vp.gate_m,
                            1.5 * vp.gate_m);
  VerticalResult res = estimate_z(caster_, filter_.pose().p, g.offset_down, g.axis_down, r_down,
                                  g.offset_up, g.axis_up, r_up, gated, &surface_);
  if (res.status == VerticalStatus::kPropagated && supervisor_.vertical_reacquire_due(t_s))
    res = reacquire_z(g, r_down, r_up, res);
  // The height is read off the map's surfaces under the fused position: under a diverged one
  // they are another place's (a pew for the floor, another span of the vault), so the filter
  // keeps the height it has until the state is trusted again.
  if (supervisor_.diverged()) res.status = VerticalStatus::kPropagated;
  ve.z_m = res.z_m;
  ve.status = res.status;
  ve.obstacle_below = res.obstacle_below;
  const bool valid = res.status != VerticalStatus::kPropagated;
  if (valid) {
    // A lone up reading (a far, sparsely surveyed ceiling) counts for less.
    const double sigma = res.status == VerticalStatus::kUp ? vp.sigma_up_only_m : vp.sigma_m;
    filter_.update_z(res.z_m, sigma * sigma);
  } else {
    ve.z_m = filter_.pose().p.z();
  }
  supervisor_.vertical_ran(t_s, valid);
  vertical_.push_back(ve);
}

VerticalResult Localizer::reacquire_z(const RangeGeometry& g, double r_down, double r_up,
                                      const VerticalResult& fallback) const {
  // Without a valid estimate for a while (a wrong start height, a long gap): re-acquire at the
  // height nearest the prediction, within reacquire_gate_m, where both readings fit the map.
  const VerticalParams& vp = params_.vertical;
  for (int k = 1; k <= int(vp.reacquire_gate_m / 0.05); ++k) {
    for (int sign : {1, -1}) {
      const Vec3 p = filter_.pose().p + Vec3(0.0, 0.0, sign * 0.05 * k);
      const VerticalResult r = estimate_z(caster_, p, g.offset_down, g.axis_down, r_down,
                                          g.offset_up, g.axis_up, r_up, vp, &surface_);
      if (r.status == VerticalStatus::kBoth) return r;
    }
  }
  return fallback;
}

}  // namespace dronument
