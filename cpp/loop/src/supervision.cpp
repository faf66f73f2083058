// SPDX-License-Identifier: BSD-3-Clause
// The closed loop's side of the safety supervisor: what it observes (never the true state) and
// how its reactions are flown.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "dronument/core/check.hpp"
#include "dronument/estimation/so3.hpp"
#include "dronument/loop/closed_loop.hpp"
#include "dronument/map/distance_field.hpp"
#include "dronument/sensors/streams.hpp"
#include "dronument/tracker/horizon_model.hpp"

namespace dronument {
namespace {

constexpr double kHoldHorizonS = 3600.0;
constexpr double kFailsafeBrakeMps2 = 3.0;  // the failsafe landing's horizontal braking limit
// An estimate that moves this far in one cycle beyond its velocity (a reset of the localizer, a
// false fix, a height read from another surface) has jumped; a landing holds this long after a
// jump (and as long as the fused state is diverged) before it is laid out again.
constexpr double kEstimateJumpM = 0.3;
constexpr double kLandingDoubtS = 0.5;

// The newest message of a row-per-message stream (a scan, a depth image) as doubles.
std::vector<double> last_row(const FloatRows& rows) {
  const Eigen::Index last = rows.rows() - 1;
  std::vector<double> out(size_t(rows.cols()));
  for (Eigen::Index k = 0; k < rows.cols(); ++k) out[size_t(k)] = rows(last, k);
  return out;
}

// Keeps a stream's stamps of the last second.
template <typename Seen>
void count(Seen& seen, const VecX& stamps) {
  for (Eigen::Index k = 0; k < stamps.size(); ++k) seen.stamps.push_back(stamps[k]);
  if (!seen.stamps.empty()) {
    const double newest = seen.stamps.back();
    while (seen.stamps.front() <= newest - 1.0) seen.stamps.pop_front();
  }
}

template <typename Seen>
StreamInput stream_input(bool present, const Seen& seen) {
  StreamInput in;
  in.present = present;
  in.last_message_s = seen.last_s;
  in.frozen = seen.frozen;
  in.blank = seen.blank;
  return in;
}

// Bit for bit the same values (a NaN, no return, repeats a NaN).
bool same(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
}

// Notes a message's values: frozen when they repeat the previous ones exactly (noise makes
// that impossible for a working sensor) and hold a finite value, blank when none is finite.
template <typename Seen>
void see(Seen& seen, double t_s, const std::vector<double>& values) {
  seen.last_s = t_s;
  seen.frozen =
      !seen.previous.empty() && same(values, seen.previous) &&
      std::any_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
  seen.blank =
      std::none_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
  seen.previous = values;
}

Trajectory constant_trajectory(double t_s, const Vec3& p, double yaw) {
  VecX t(2), yaw_rad(2);
  t << t_s, t_s + kHoldHorizonS;
  yaw_rad << yaw, yaw;
  Points P(2, 3), Z = Points::Zero(2, 3);
  P.row(0) = P.row(1) = p.transpose();
  return Trajectory(t, P, Z, Z, yaw_rad);
}

// Straight down from `from` at `speed_mps` to `bottom_z`, then holding there.
Trajectory descent(double t_s, const Vec3& from, double bottom_z, double speed_mps, double yaw) {
  const double drop = std::max(from.z() - bottom_z, 0.0);
  const double duration = std::max(drop / speed_mps, 0.01);
  const int n = std::max(int(std::ceil(duration / 0.05)), 1) + 2;
  VecX t(n), yaw_rad = VecX::Constant(n, yaw);
  Points P(n, 3), V = Points::Zero(n, 3), A = Points::Zero(n, 3);
  for (int k = 0; k < n - 1; ++k) {
    const double s = std::min(double(k) * 0.05, duration);
    t[k] = t_s + double(k) * 0.05;
    P.row(k) = (from - Vec3(0.0, 0.0, drop * s / duration)).transpose();
    if (k < n - 2) V(k, 2) = -drop / duration;
  }
  t[n - 1] = t[n - 2] + kHoldHorizonS;
  P.row(n - 1) = P.row(n - 2);
  return Trajectory(t, P, V, A, yaw_rad);
}

// Over to `spot` at the present height (0.5 m/s, at rest at both ends), 0.5 s of hover, then
// straight down at `speed_mps` to `bottom_z` and holding there (as `descent`).
Trajectory landing_path(double t_s, const Vec3& from, const Vec3& spot, double bottom_z,
                        double speed_mps, double yaw) {
  const Vec3 over(spot.x(), spot.y(), from.z());
  const double way = (over - from).norm();
  if (way < 0.05) return descent(t_s, from, bottom_z, speed_mps, yaw);
  const double move_s = std::max(way / 0.5, 0.1);
  const int n = std::max(int(std::ceil(move_s / 0.05)), 1);
  const double drop = std::max(over.z() - bottom_z, 0.0);
  const double down_s = std::max(drop / speed_mps, 0.01);
  const int m = std::max(int(std::ceil(down_s / 0.05)), 1);
  // n + 1 samples across, then m + 1 down (the first 0.5 s after arriving), then the hold.
  VecX t(n + m + 3), yaw_rad = VecX::Constant(n + m + 3, yaw);
  Points P(n + m + 3, 3), V = Points::Zero(n + m + 3, 3), A = Points::Zero(n + m + 3, 3);
  for (int k = 0; k <= n; ++k) {
    const double s = double(k) / n;
    t[k] = t_s + s * move_s;
    P.row(k) = (from + s * s * (3.0 - 2.0 * s) * (over - from)).transpose();
    V.row(k) = (6.0 * s * (1.0 - s) / move_s * (over - from)).transpose();
  }
  const double t_down = t_s + move_s + 0.5;
  for (int k = 0; k <= m; ++k) {
    const double s = double(k) / m;
    t[n + 1 + k] = t_down + s * down_s;
    P.row(n + 1 + k) = (over - Vec3(0.0, 0.0, drop * s)).transpose();
    if (k < m) V(n + 1 + k, 2) = -drop / down_s;
  }
  t[n + m + 2] = t[n + m + 1] + kHoldHorizonS;
  P.row(n + m + 2) = P.row(n + m + 1);
  return Trajectory(t, P, V, A, yaw_rad);
}

}  // namespace

// Whether the guard's column (15 cm wider) from `p`'s height down to the floor holds nothing
// the map knows to be occupied or does not know (rim and half-rim samples every 10 cm).
bool ClosedLoop::column_clear(const Vec3& p) const {
  const double floor_map = std::isfinite(params_.floor_height_world_m)
                               ? params_.floor_height_world_m - params_.map_origin_world_m.z()
                               : rest_z_map_ - params_.vehicle.rest_height_m;
  // The guard and 15 cm for the tracking error of a vehicle that may be damaged.
  const double r = params_.vehicle.guard_radius_m + 0.15;
  std::vector<Vec3> q;
  for (double z = floor_map + 0.12; z <= p.z() + 1e-9; z += 0.1) {
    q.emplace_back(p.x(), p.y(), z);
    for (int a = 0; a < 16; ++a) {
      const double th = 2.0 * M_PI * a / 16.0;
      q.emplace_back(p.x() + r * std::cos(th), p.y() + r * std::sin(th), z);
      if (a % 2 == 0)
        q.emplace_back(p.x() + 0.5 * r * std::cos(th), p.y() + 0.5 * r * std::sin(th), z);
    }
  }
  if (q.empty()) return true;
  const OccupancyVector occupancy =
      map_.occupancy(Eigen::Map<const Points>(q.data()->data(), Eigen::Index(q.size()), 3));
  return (occupancy.array() == 0).all();
}

// The landing spot for a landing that begins at `from`: `from` itself when its column is clear,
// else the nearest clear spot within 2 m (rings of 16 every 0.2 m) reachable straight across at
// the present height with the guard clear of the map's surfaces; `from` when there is none.
Vec3 ClosedLoop::landing_spot(const Vec3& from) const {
  if (column_clear(from)) return from;
  const DistanceField& field = map_.distance_field();
  const double r = params_.vehicle.guard_radius_m;
  for (double ring = 0.2; ring <= 2.0 + 1e-9; ring += 0.2) {
    for (int a = 0; a < 16; ++a) {
      const double th = 2.0 * M_PI * a / 16.0;
      const Vec3 spot = from + ring * Vec3(std::cos(th), std::sin(th), 0.0);
      bool way = true;
      for (double s = 0.0; s <= ring && way; s += 0.05)
        way = field.lookup(from + s * Vec3(std::cos(th), std::sin(th), 0.0), 0.0f) >= r;
      if (way && column_clear(spot)) return spot;
    }
  }
  return from;
}

void ClosedLoop::note_messages(const SensorMessages& m) {
  count(lidar_seen_, m.lidar.stamp_s);
  if (!m.imu.empty()) count(imu_seen_, m.imu[0].stamp_s);
  count(down_seen_, m.range_down.stamp_s);
  count(up_seen_, m.range_up.stamp_s);
  count(depth_seen_, m.depth.stamp_s);
  const Eigen::Index ns = m.lidar.stamp_s.size();
  if (ns > 0) see(lidar_seen_, m.lidar.stamp_s[ns - 1], last_row(m.lidar.range_m));
  if (!m.imu.empty() && m.imu[0].stamp_s.size() > 0) {
    const ImuReadings& imu = m.imu[0];
    const Eigen::Index k = imu.stamp_s.size() - 1;
    see(imu_seen_, imu.stamp_s[k],
        {imu.gyro_rps(k, 0), imu.gyro_rps(k, 1), imu.gyro_rps(k, 2), imu.accel_mps2(k, 0),
         imu.accel_mps2(k, 1), imu.accel_mps2(k, 2)});
  }
  // A rangefinder reads NaN beyond its range (a high vault, the floor below the minimum):
  // normal, so never blank; a repeated finite value is frozen.
  for (auto [readings, seen] : {std::pair{&m.range_down, &down_seen_}, {&m.range_up, &up_seen_}}) {
    const Eigen::Index k = readings->stamp_s.size() - 1;
    if (k < 0) continue;
    see(*seen, readings->stamp_s[k], {readings->range_m[k]});
    seen->blank = false;
  }
  const Eigen::Index nd = m.depth.stamp_s.size();
  if (nd > 0) {
    const std::vector<double> image = last_row(m.depth.depth_m);
    see(depth_seen_, m.depth.stamp_s[nd - 1], image);
    // The frame's points in the map frame, placed with the estimate (never the true pose).
    const StateEstimate& e = estimate_map_;
    depth_points_map_.resize(0, 3);
    depth_frame_ = DepthFrame{};
    depth_frame_.directions_map.resize(0, 3);
    if (e.p_world.allFinite() && e.q_world_body.coeffs().allFinite() &&
        depth_rays_body_.size() == image.size()) {
      const Mat3 R = e.q_world_body.normalized().toRotationMatrix();
      const Vec3 o = e.p_world + R * params_.sensors.depth.mount.p_body_m;
      Eigen::Index n = 0;
      depth_points_map_.resize(Eigen::Index(image.size()), 3);
      DepthFrame& frame = depth_frame_;
      frame.stamp_s = m.depth.stamp_s[nd - 1];
      frame.origin_map = o;
      frame.directions_map.resize(Eigen::Index(image.size()), 3);
      frame.range_m.resize(Eigen::Index(image.size()));
      frame.supported.assign(image.size(), 0);
      // A pixel counts when two of its four neighbours see the same surface (within 5 % of its
      // depth): a surface covers neighbouring pixels, a dust return or speckle stands alone.
      const int width = params_.sensors.depth.width, height = params_.sensors.depth.height;
      auto similar = [&](int u, int v, double depth) {
        if (u < 0 || v < 0 || u >= width || v >= height) return false;
        const double other = image[size_t(v * width + u)];
        return std::isfinite(other) && std::abs(other - depth) <= 0.05 * depth;
      };
      for (size_t k = 0; k < image.size(); ++k) {
        const Vec3 ray_map = R * depth_rays_body_[k];
        frame.directions_map.row(Eigen::Index(k)) = ray_map.transpose();
        frame.range_m[Eigen::Index(k)] = std::nan("");
        if (!std::isfinite(image[k])) continue;
        const int u = int(k) % width, v = int(k) / width;
        const double depth = image[k];
        const double range = depth / depth_axial_[k];  // depth is along the optical axis
        frame.range_m[Eigen::Index(k)] = range;
        if (int(similar(u - 1, v, depth)) + int(similar(u + 1, v, depth)) +
                int(similar(u, v - 1, depth)) + int(similar(u, v + 1, depth)) <
            2)
          continue;
        frame.supported[k] = 1;
        depth_points_map_.row(n++) = (o + ray_map * range).transpose();
      }
      depth_points_map_.conservativeResize(n, 3);
    }
  }
}

SafetyInputs ClosedLoop::safety_inputs(const StateEstimate& e) const {
  SafetyInputs in;
  const SensorSuiteParams& sp = params_.sensors;
  in.lidar = stream_input(true, lidar_seen_);
  in.imu = stream_input(sp.imu_count > 0, imu_seen_);
  in.range_down = stream_input(sp.range_down.rate_hz > 0.0, down_seen_);
  in.range_up = stream_input(sp.range_up.rate_hz > 0.0, up_seen_);
  in.depth = stream_input(sp.depth.rate_hz > 0.0, depth_seen_);
  in.lidar.rate_hz = rate_of(lidar_seen_);
  in.imu.rate_hz = rate_of(imu_seen_);
  in.range_down.rate_hz = rate_of(down_seen_);
  in.range_up.rate_hz = rate_of(up_seen_);
  in.depth.rate_hz = rate_of(depth_seen_);
  // The estimate: propagated at IMU rate by the navigator, corrected by the fused state.
  const InertialNavigator& nav = localizer_.global().navigator();
  in.estimate_time_s = nav.initialized() ? nav.t_s() : t0_s_;
  in.estimate_valid = e.p_world.allFinite() && e.v_world.allFinite() &&
                      e.q_world_body.coeffs().allFinite() && e.omega_body.allFinite();
  const auto& mcl = localizer_.global().estimates();
  if (!mcl.empty()) {
    const MclStatus s = mcl.back().mcl.status;
    in.mcl = s == MclStatus::kLost                                      ? MclHealth::kLost
             : s == MclStatus::kSearching || s == MclStatus::kAmbiguous ? MclHealth::kAmbiguous
                                                                        : MclHealth::kOk;
  }
  in.estimate_diverged = localizer_.supervisor().diverged();
  for (auto it = localizer_.local().rbegin();
       it != localizer_.local().rend() && it->status == LocalStatus::kRejected; ++it)
    ++in.icp_rejected_run;
  if (!localizer_.fused().empty()) {
    const FusedEstimate& f = localizer_.fused().back();
    in.position_cov_trace_m2 = f.covariance.topLeftCorner<3, 3>().trace();
  }
  // The estimate the controllers read against the global localization (carried to now with
  // the navigator's velocity): a fused state or an estimate gone astray shows here.
  if (!mcl.empty() && mcl.back().mcl.status == MclStatus::kConverged) {
    const Vec3 p_mcl = mcl.back().mcl.pose.p + nav.v_world() * std::max(0.0, t_s_ - mcl.back().t_s);
    in.mcl_fused_disagreement_m = in.estimate_valid ? (p_mcl - e.p_world).head<2>().norm()
                                                    : std::numeric_limits<double>::quiet_NaN();
  }
  // The innovation: the newest accepted ICP fix (within 0.5 s, carried to now with the
  // navigator's velocity) against the estimate the controllers read.
  for (auto it = localizer_.local().rbegin(); it != localizer_.local().rend(); ++it) {
    if (it->status != LocalStatus::kOk) continue;
    if (t_s_ - it->t_s <= 0.5 && in.estimate_valid) {
      const Eigen::Vector2d p_icp =
          it->pose.head<2>() + nav.v_world().head<2>() * std::max(0.0, t_s_ - it->t_s);
      in.innovation_m = (p_icp - e.p_world.head<2>()).norm();
      in.innovation_heading_rad =
          wrap_angle(it->pose[2] - yaw_of(e.q_world_body.normalized().toRotationMatrix()));
    }
    break;
  }
  // The safety area: the map's known free space.
  if (in.estimate_valid) {
    const Points here = e.p_world.transpose();
    in.inside_safety_area = map_.occupancy(here)[0] == 0;
  }
  for (const FaultDrill& f : faults_)
    if (f.kind == FaultKind::kCovarianceGrowth && f.active(t_s_))
      in.position_cov_trace_m2 += f.size * (t_s_ - f.onset_s);
  // Control, from the estimate and the commands.
  // Landing: once the reference presses into the floor and the estimate stands at resting
  // height, the vehicle is down (the touchdown detector confirms it); the flight checks stop.
  Vec3 p_des, v_des, a_des;
  double yaw_des = 0.0;
  desired_.interpolate(t_s_, p_des, v_des, a_des, yaw_des);
  const bool down = airborne_ && p_des.z() <= rest_z_map_ && e.p_world.z() <= rest_z_map_ + 0.05;
  in.airborne = phase_ == FlightPhase::kFlying && !down;
  in.controller_switched = switched_;
  in.touchdown = touchdown_now_;
  in.position_error_m = (reference_.p_world - e.p_world).norm();
  const So3Command& c = control_.last_command();
  if (in.estimate_valid) {
    const Mat3 R = e.q_world_body.normalized().toRotationMatrix();
    in.tilt_rad = std::acos(std::clamp(R(2, 2), -1.0, 1.0));
    if (reaction_ != SafetyAction::kFailsafeLand && phase_ == FlightPhase::kFlying) {
      const Eigen::AngleAxisd error(Eigen::Quaterniond(R).conjugate() * c.q_world_body_des);
      in.tilt_error_rad = std::abs(error.angle()) > M_PI ? 2 * M_PI - std::abs(error.angle())
                                                         : std::abs(error.angle());
      in.heading_error_rad = wrap_angle(reference_.heading_rad - yaw_of(R));
    }
  } else {
    in.tilt_rad = in.tilt_error_rad = in.heading_error_rad = std::nan("");
  }
  const double max_thrust_n =
      params_.vehicle.rotor_count * params_.vehicle.thrust_coefficient_n_per_rad2_s2 *
      params_.vehicle.max_rotor_speed_rad_s * params_.vehicle.max_rotor_speed_rad_s;
  // The most loaded motor's share of its maximum thrust (a weak rotor saturates first).
  const RotorVector& speed = control_.last_rotor_command();
  const double max_speed = params_.vehicle.max_rotor_speed_rad_s;
  in.throttle = speed.size() ? speed.cwiseAbs2().maxCoeff() / (max_speed * max_speed)
                             : c.thrust_n / max_thrust_n;
  in.obstacle_distance_m = obstacle_distance(e);
  in.stopping_distance_m = stopping_distance(e);
  in.battery = battery_.status();
  const double floor_map = params_.floor_height_world_m - params_.map_origin_world_m.z();
  in.height_above_ground_m = std::isfinite(floor_map) ? e.p_world.z() - floor_map : e.p_world.z();
  in.distance_to_takeoff_m = (e.p_world - takeoff_map_).head<2>().norm();
  in.z_world_m = e.p_world.z() + params_.map_origin_world_m.z();
  in.command = pending_command_;
  in.operator_heartbeat_s = link_up_ ? t_s_ : last_heartbeat_s_;
  return in;
}

bool ClosedLoop::supervise(const StateEstimate& estimate) {
  if (link_up_) last_heartbeat_s_ = t_s_;
  // How far the estimate moved since the last cycle beyond its own velocity (a reset of the
  // localizer shows here).
  const double jump_m =
      (estimate.p_world - supervised_p_ - supervised_v_ * (t_s_ - supervised_t_)).norm();
  supervised_p_ = estimate.p_world;
  supervised_v_ = estimate.v_world;
  supervised_t_ = t_s_;
  if (jump_m > kEstimateJumpM) jump_t_s_ = t_s_;
  const SafetyInputs in = safety_inputs(estimate);
  obstacle_m_ = in.obstacle_distance_m;
  disagreement_m_ = in.mcl_fused_disagreement_m;
  stopping_m_ = in.stopping_distance_m;
  const SafetyStatus& status = safety_.step(t_s_, in);
  pending_command_ = OperatorCommand::kNone;
  switched_ = false;
  touchdown_now_ = false;
  bool replaced = false;
  if (status.mode != mode_seen_ && status.action < SafetyAction::kHold)
    replaced = follow_mode(status.mode, estimate);
  else if (reaction_ != SafetyAction::kNone && reaction_ != SafetyAction::kDisarm &&
           status.action < SafetyAction::kHold && phase_ == FlightPhase::kFlying)
    // The supervisor dropped its reaction in the same mode (a resume once no cause demands
    // it): the mode's reference again, in the autonomous mode the mission from where it was
    // left, shifted to now.
    replaced = follow_mode(status.mode, estimate);
  if (have_set_point_ && status.mode != FlightMode::kAutonomous &&
      status.action < SafetyAction::kHold && phase_ == FlightPhase::kFlying) {
    Vec3 target = pending_set_point_;
    set_point_limited_ = false;
    if (status.mode == FlightMode::kSemiAutonomous && estimate.p_world.allFinite())
      target = filter_set_point(estimate.p_world, target, set_point_limited_);
    flown_set_point_ = target;
    const double left = mission_left_s_;
    replace_desired(constant_trajectory(t_s_, target, pending_yaw_));
    mission_left_s_ = std::isnan(left) ? t_s_ : left;
    replaced = true;
  }
  have_set_point_ = false;
  // A landing does not descend on an estimate in doubt (the fused state diverged, or just
  // jumped): it holds level without position feedback, and once the estimate is trusted again
  // it is laid out from where the estimate now puts the vehicle, the spot checked under it.
  const bool doubt = in.estimate_diverged || t_s_ - jump_t_s_ < kLandingDoubtS;
  if (status.action == reaction_ && reaction_ == SafetyAction::kLand &&
      phase_ == FlightPhase::kFlying) {
    if (doubt && !landing_held_) {
      hold_landing();
      return true;
    }
    if (!doubt && landing_held_) {
      landing_held_ = false;
      replan_landing(estimate);
      return true;
    }
  }
  if (status.action == reaction_ || status.action < SafetyAction::kHold) return replaced;
  react(status.action, estimate);
  if (reaction_ == SafetyAction::kLand && doubt && phase_ == FlightPhase::kFlying) hold_landing();
  return true;
}

void ClosedLoop::hold_landing() {
  landing_held_ = true;
  ++landing_holds_;
  replace_desired(constant_trajectory(t_s_, reference_.p_world, reference_.heading_rad));
}

void ClosedLoop::set_point(const Vec3& p_map, double yaw_rad) {
  require(p_map.allFinite() && std::isfinite(yaw_rad),
          "set_point: position and heading must be finite");
  pending_set_point_ = p_map;
  pending_yaw_ = yaw_rad;
  have_set_point_ = true;
}

// Into an operator's mode: hover where the vehicle is until the operator's set-points; back
// to the autonomous mode: the mission from where it was left, shifted to now (the tracker
// brings the vehicle from where it is to the mission's point).
bool ClosedLoop::follow_mode(FlightMode mode, const StateEstimate& estimate) {
  const FlightMode was = mode_seen_;
  mode_seen_ = mode;
  reaction_ = SafetyAction::kNone;
  if (mode != FlightMode::kAutonomous) {
    if (was != FlightMode::kAutonomous && !std::isnan(flown_set_point_.x())) return false;
    const Vec3 here = estimate.p_world.allFinite() ? Vec3(estimate.p_world) : reference_.p_world;
    const double left = mission_left_s_;
    replace_desired(constant_trajectory(t_s_, here, reference_.heading_rad));
    mission_left_s_ = std::isnan(left) ? t_s_ : left;
    return true;
  }
  if (std::isnan(mission_left_s_)) return false;
  const double left = mission_left_s_, shift = t_s_ - left;
  const double end = std::max(mission_.t_end(), left + 0.1);
  const int n = std::max(int(std::ceil((end - left) / 0.05)), 1) + 1;
  VecX t(n), yaw(n);
  Points P(n, 3), V(n, 3), A(n, 3);
  for (int k = 0; k < n; ++k) {
    const double tm = std::min(left + 0.05 * k, end);
    Vec3 p, v, a;
    mission_at(tm, p, v, a, yaw[k]);
    t[k] = left + 0.05 * k + shift;
    P.row(k) = p.transpose(), V.row(k) = v.transpose(), A.row(k) = a.transpose();
  }
  replace_desired(Trajectory(t, P, V, A, yaw));
  mission_left_s_ = std::nan("");
  flown_set_point_.setConstant(std::nan(""));
  return true;
}

bool ClosedLoop::depth_blocked(const Vec3& q) const {
  const double r = params_.vehicle.guard_radius_m - 0.05;
  const double half_height = 0.5 * params_.vehicle.guard_height_m + 0.1;
  int inside = 0;
  for (Eigen::Index k = 0; k < depth_points_map_.rows(); ++k) {
    const Vec3 d = depth_points_map_.row(k).transpose() - q;
    if (std::abs(d.z()) <= half_height && d.head<2>().norm() <= r && ++inside >= 6) return true;
  }
  return false;
}

Vec3 ClosedLoop::filter_set_point(const Vec3& from, const Vec3& to, bool& limited) const {
  limited = false;
  const Vec3 way = to - from;
  const double length = way.norm();
  if (!(length > 1e-6)) return to;
  const Vec3 u = way / length;
  const double r = params_.vehicle.guard_radius_m, margin = params_.safety.obstacle_margin_m;
  const DistanceField& field = map_.distance_field();
  const double here = field.lookup(from, 0.0f);
  for (double s = 0.05; s <= length + 0.05 - 1e-9; s += 0.05) {
    const Vec3 q = from + std::min(s, length) * u;
    const double d = field.lookup(q, 0.0f);
    // Closing in on a surface (moving away from one the vehicle is near is allowed).
    if ((d < r + margin && d < here - 0.02) || depth_blocked(q)) {
      limited = true;
      return from + std::max(s - margin, 0.0) * u;
    }
  }
  return to;
}

void ClosedLoop::set_mission(Trajectory desired) {
  if (reaction_ != SafetyAction::kNone)
    throw std::runtime_error(std::string("set_mission: the supervisor's reaction (") +
                             name(reaction_) + ") is being flown");
  if (safety_.status().mode != FlightMode::kAutonomous)
    throw std::runtime_error(std::string("set_mission: the supervisor's mode is ") +
                             name(safety_.status().mode) + ", not autonomous");
  require(desired.t_begin() <= t_s_ + 1e-9, [&] {
    return "set_mission: the trajectory begins at " + std::to_string(desired.t_begin()) +
           " s, after now (" + std::to_string(t_s_) + " s): it must cover now";
  });
  // The touchdown's cue: a desired pose above the floor up to now counts even if no record
  // has seen it yet (a landing mission set at once).
  Vec3 p, v, a;
  double yaw = 0.0;
  desired_.interpolate(t_s_, p, v, a, yaw);
  if (phase_ == FlightPhase::kFlying && p.z() > rest_z_map_ + 0.2) airborne_ = true;
  // The way flown before the new mission begins (every 0.05 s), for a return to takeoff.
  const double t_begin = desired.t_begin();
  if (t_begin > t0_s_ + 1e-9) {
    const int n = int(std::ceil((t_begin - t0_s_) / 0.05 - 1e-9)) + 1;
    VecX t(n), yaw_rad(n);
    Points P(n, 3), V(n, 3), A(n, 3);
    for (int k = 0; k < n; ++k) {
      t[k] = std::min(t0_s_ + 0.05 * k, t_begin);
      mission_at(t[k], p, v, a, yaw_rad[k]);
      P.row(k) = p.transpose(), V.row(k) = v.transpose(), A.row(k) = a.transpose();
    }
    flown_before_ = Trajectory(t, P, V, A, yaw_rad);
  } else {
    flown_before_.reset();
  }
  mission_ = desired;
  desired_ = std::move(desired);
  if (params_.reference_stage == ReferenceStage::kDirect)
    tracker_ = std::make_unique<DirectReference>(desired_);
  else
    tracker_ = std::make_unique<MpcReference>(desired_, params_.tracker);
  switched_ = true;
}

void ClosedLoop::mission_at(double t_s, Vec3& p, Vec3& v, Vec3& a, double& yaw) const {
  if (flown_before_ && t_s < mission_.t_begin())
    flown_before_->interpolate(t_s, p, v, a, yaw);
  else
    mission_.interpolate(t_s, p, v, a, yaw);
}

void ClosedLoop::replace_desired(Trajectory desired) {
  if (std::isnan(mission_left_s_)) mission_left_s_ = t_s_;
  desired_ = std::move(desired);
  if (params_.reference_stage == ReferenceStage::kDirect)
    tracker_ = std::make_unique<DirectReference>(desired_);
  else
    tracker_ = std::make_unique<MpcReference>(desired_, params_.tracker);
  control_.reset();
  switched_ = true;
}

// A reaction replaces what the vehicle flies. Hold and terminate hover where the vehicle is;
// return flies the desired trajectory flown so far backwards and lands at its start; land
// descends in place through the floor until the touchdown; a failsafe landing flies level
// without position feedback; disarm stops the motors.
double ClosedLoop::landing_bottom_map() const {
  const double floor_map = params_.floor_height_world_m - params_.map_origin_world_m.z();
  return (std::isfinite(floor_map) ? floor_map : rest_z_map_) - 0.3;
}

void ClosedLoop::replan_landing(const StateEstimate& estimate) {
  if (!estimate.p_world.allFinite()) return;
  const Vec3 from = estimate.p_world;
  landing_spot_map_ = landing_spot(from);
  replace_desired(landing_path(t_s_, from, landing_spot_map_, landing_bottom_map(),
                               params_.safety.land_speed_mps, reference_.heading_rad));
  ++landing_replans_;
}

void ClosedLoop::react(SafetyAction action, const StateEstimate& estimate) {
  reaction_ = action;
  landing_held_ = false;
  const double yaw = reference_.heading_rad;
  const double bottom = landing_bottom_map();
  const double land_speed = params_.safety.land_speed_mps;
  switch (action) {
    case SafetyAction::kHold:
    case SafetyAction::kTerminateTrajectory:
      // Where the vehicle is (the reference runs ahead of it in motion); the MPC brakes to it.
      replace_desired(constant_trajectory(
          t_s_, estimate.p_world.allFinite() ? Vec3(estimate.p_world) : reference_.p_world, yaw));
      break;
    case SafetyAction::kReturnToTakeoff: {
      // The way it came, at the pace it came (known free: it was checked before flight), from
      // where the mission was left.
      const double left_s = std::isnan(mission_left_s_) ? t_s_ : mission_left_s_;
      const double span = std::max(left_s - t0_s_, 0.05);
      const int n = std::max(int(std::ceil(span / 0.05)), 1) + 1;
      // n samples back along the mission, then a 1 s hover over its start, the descent through
      // the floor and the hold there.
      VecX t(n + 3), yaw_rad(n + 3);
      Points P(n + 3, 3), V = Points::Zero(n + 3, 3), A = Points::Zero(n + 3, 3);
      for (int k = 0; k < n; ++k) {
        const double back = std::max(left_s - double(k) * span / double(n - 1), t0_s_);
        Vec3 p, v, a;
        double y = 0.0;
        mission_at(back, p, v, a, y);
        t[k] = t_s_ + double(k) * span / double(n - 1);
        P.row(k) = p.transpose();
        V.row(k) = -v.transpose();
        A.row(k) = a.transpose();
        yaw_rad[k] = y;
      }
      const Vec3 home = P.row(n - 1).transpose();
      const double drop = std::max(home.z() - bottom, 0.0);
      t[n] = t[n - 1] + 1.0;
      P.row(n) = home.transpose();
      t[n + 1] = t[n] + std::max(drop / land_speed, 0.1);
      P.row(n + 1) = (home - Vec3(0, 0, drop)).transpose();
      t[n + 2] = t[n + 1] + kHoldHorizonS;
      P.row(n + 2) = P.row(n + 1);
      yaw_rad.tail(3).setConstant(yaw_rad[n - 1]);
      replace_desired(Trajectory(t, P, V, A, yaw_rad));
      break;
    }
    case SafetyAction::kLand: {
      // Down from the reference (on the way planned clear, where the vehicle is held) where the
      // map knows the guard's column to be clear, the nearest such spot else.
      landing_spot_map_ = landing_spot(reference_.p_world);
      replace_desired(
          landing_path(t_s_, reference_.p_world, landing_spot_map_, bottom, land_speed, yaw));
      airborne_ = true;
      break;
    }
    case SafetyAction::kFailsafeLand:
      // (The failsafe landing's descent is the record's desired path and the touchdown's cue;
      // the controller flies it level, without position feedback.)
      landing_spot_map_ = reference_.p_world;
      replace_desired(descent(t_s_, reference_.p_world, bottom, land_speed, yaw));
      airborne_ = true;
      break;
    case SafetyAction::kDisarm:
      switched_ = true;
      break;
    default:
      break;
  }
}

double ClosedLoop::rate_of(const StreamSeen& seen) const {
  if (t_s_ - t0_s_ < 1.0) return std::numeric_limits<double>::infinity();
  size_t n = 0;
  for (auto it = seen.stamps.rbegin(); it != seen.stamps.rend() && *it > t_s_ - 1.0; ++it) ++n;
  return double(n);
}

double ClosedLoop::stopping_distance(const StateEstimate& e) const {
  const double speed = e.v_world.head<2>().norm();
  if (!std::isfinite(speed)) return std::numeric_limits<double>::infinity();
  // Half the tracker's horizontal deceleration (its jerk limit and the controller's lag make
  // the braking slower than the box allows), after 0.3 s of reaction (the supervisor's period,
  // the jerk's rise).
  const double decel = 0.5 * params_.tracker.horizontal.acceleration;
  return speed * speed / (2.0 * decel) + speed * 0.3;
}

// How far the vehicle can fly along its path ahead before its guard touches something: the
// path is the MPC's predicted positions (a straight line along the velocity for 3 s with the
// direct stage), walked from the estimate; contact is a mapped surface closer than the guard's
// radius to a point of the path (the map's distance field), or six or more points of the newest
// depth frame inside the guard's cylinder there (5 cm narrower, 10 cm taller: a person,
// anything the map lacks; scattered returns of dust are not six). The distance is the arc
// length to the first contact. Hovering, or within 0.3 m of resting height (the path is walked
// down to there: a landing's floor is not an obstacle), nothing is ahead.
double ClosedLoop::obstacle_distance(const StateEstimate& e) const {
  const double inf = std::numeric_limits<double>::infinity();
  if (!e.p_world.allFinite() || e.p_world.z() < rest_z_map_ + 0.3) return inf;
  std::vector<Vec3> path{e.p_world};
  const TrackerOutput* mpc = tracker_->last_output();
  if (mpc && mpc->horizon.rows() > 0) {
    for (Eigen::Index i = 0; i < mpc->horizon.rows(); ++i)
      path.emplace_back(mpc->horizon(i, 0), mpc->horizon(i, kChainOrder),
                        mpc->horizon(i, 2 * kChainOrder));
  } else if (e.v_world.allFinite()) {
    for (int i = 1; i <= 30; ++i) path.push_back(e.p_world + 0.1 * i * e.v_world);
  }
  const double r = params_.vehicle.guard_radius_m;
  const double half_height = 0.5 * params_.vehicle.guard_height_m + 0.1;
  const double side = r - 0.05;
  const DistanceField& field = map_.distance_field();
  // The depth points near the path at all (a box around it), once.
  Vec3 lo = path[0], hi = path[0];
  for (const Vec3& q : path) lo = lo.cwiseMin(q), hi = hi.cwiseMax(q);
  const Vec3 pad(r, r, half_height);
  std::vector<Vec3> near;
  for (Eigen::Index k = 0; k < depth_points_map_.rows(); ++k) {
    const Vec3 q = depth_points_map_.row(k).transpose();
    if ((q.array() >= (lo - pad).array()).all() && (q.array() <= (hi + pad).array()).all())
      near.push_back(q);
  }
  constexpr int kDepthPoints = 6;
  double s = 0.0;
  for (size_t i = 0; i < path.size(); ++i) {
    if (path[i].z() < rest_z_map_ + 0.3) break;  // a landing: the floor is where it goes
    if (i > 0) s += (path[i] - path[i - 1]).norm();
    if (s < 1e-3 && i > 0) continue;  // not moving: nothing is ahead
    if (i > 0 && field.lookup(path[i], 0.0f) < r) return s;
    if (i == 0) continue;
    int inside = 0;
    for (const Vec3& q : near) {
      const Vec3 d = q - path[i];
      if (std::abs(d.z()) <= half_height && d.head<2>().norm() <= side) ++inside;
    }
    if (inside >= kDepthPoints) return s;
  }
  return inf;
}

// A landing without position feedback: level but for the damping of the inertial horizontal
// velocity, thrust = weight - gain * (v_z + descent). Without a finite velocity it flies level.
// With no descent it is the hold of a landing whose estimate is in doubt.
FlightControlOutput ClosedLoop::failsafe_command(const StateEstimate& e, double descent_mps) {
  const double g = params_.vehicle.gravity_mps2, m = params_.vehicle.mass_kg;
  const double vz = std::isfinite(e.v_world.z()) ? e.v_world.z() : 0.0;
  double a_z = g - params_.failsafe_gain_n_s_per_m / m * (vz + descent_mps);
  a_z = std::clamp(a_z, 0.3 * g, 1.2 * g);
  Vec3 a(0.0, 0.0, a_z);
  if (e.v_world.head<2>().allFinite()) {
    Eigen::Vector2d damp = -params_.failsafe_damping_per_s * e.v_world.head<2>();
    if (damp.norm() > kFailsafeBrakeMps2) damp *= kFailsafeBrakeMps2 / damp.norm();
    a.head<2>() = damp;
  }
  const double yaw = e.q_world_body.coeffs().allFinite()
                         ? yaw_of(e.q_world_body.normalized().toRotationMatrix())
                         : 0.0;
  return control_.step_accelerate(e, a, yaw, params_.dt_s);
}

void ClosedLoop::add_fault(const FaultDrill& fault) {
  validate(fault);
  require(fault.kind != FaultKind::kMotorLoss || fault.rotor < params_.vehicle.rotor_count, [&] {
    return "fault motor_loss: rotor " + std::to_string(fault.rotor) + " but the vehicle has " +
           std::to_string(params_.vehicle.rotor_count) + " rotors";
  });
  faults_.push_back(fault);
  faults_.back().direction.normalize();
  fault_started_.push_back(0);
}

// The battery's extra resistance and the rotors' efficiency follow the active faults; a runaway
// replaces the desired trajectory once, at its onset.
void ClosedLoop::apply_faults() {
  double sag_ohm = 0.0;
  RotorVector efficiency = RotorVector::Ones(params_.vehicle.rotor_count);
  for (size_t i = 0; i < faults_.size(); ++i) {
    const FaultDrill& f = faults_[i];
    const bool active = f.active(t_s_);
    if (f.kind == FaultKind::kBatterySag && active) sag_ohm += f.size;
    if (f.kind == FaultKind::kMotorLoss && active) efficiency[f.rotor] *= 1.0 - f.size;
    if (f.kind == FaultKind::kReferenceRunaway && active && !fault_started_[i] &&
        steps_ % params_.control_every == 0 && phase_ == FlightPhase::kFlying) {
      fault_started_[i] = 1;
      const double run_s = std::min(f.duration_s, kHoldHorizonS);
      VecX t(2), yaw(2);
      t << t_s_, t_s_ + run_s;
      yaw.setConstant(reference_.heading_rad);
      Points P(2, 3), V(2, 3), A = Points::Zero(2, 3);
      P.row(0) = reference_.p_world.transpose();
      P.row(1) = (reference_.p_world + f.direction * f.size * run_s).transpose();
      V.row(0) = V.row(1) = (f.direction * f.size).transpose();
      const double left = mission_left_s_;
      replace_desired(Trajectory(t, P, V, A, yaw));
      mission_left_s_ = left;  // a wrong reference is not a reaction: the mission was not left
    }
  }
  if (battery_.fault_resistance_ohm() != sag_ohm) battery_.set_fault_resistance_ohm(sag_ohm);
  for (int k = 0; k < params_.vehicle.rotor_count; ++k)
    if (vehicle_.rotor_efficiency()[k] != efficiency[k])
      vehicle_.set_rotor_efficiency(k, efficiency[k]);
}

// A false fix is taken once, at its onset, between the localizer's messages and the estimate
// formed from its outputs.
void ClosedLoop::apply_false_fixes() {
  for (size_t i = 0; i < faults_.size(); ++i) {
    const FaultDrill& f = faults_[i];
    if (f.kind != FaultKind::kFalseFix || !f.active(t_s_) || fault_started_[i]) continue;
    fault_started_[i] = 1;
    localizer_.take_false_fix(f.direction * f.size);
  }
}

void ClosedLoop::fault_estimate(StateEstimate& e) const {
  for (const FaultDrill& f : faults_) {
    if (!f.active(t_s_)) continue;
    if (f.kind == FaultKind::kEstimateDrift) e.p_world += f.direction * f.size * (t_s_ - f.onset_s);
    if (f.kind == FaultKind::kEstimateJump) e.p_world += f.direction * f.size;
    if (f.kind == FaultKind::kEstimateNan) e.p_world.x() = std::numeric_limits<double>::quiet_NaN();
  }
}

}  // namespace dronument
