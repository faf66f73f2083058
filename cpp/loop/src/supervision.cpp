// SPDX-License-Identifier: BSD-3-Clause
// The closed loop's side of the safety supervisor: what it observes (never the true state) and
// how its reactions are flown.
#include <algorithm>
#include <cmath>

#include "dronument/estimation/so3.hpp"
#include "dronument/loop/closed_loop.hpp"

namespace dronument {
namespace {

constexpr double kHoldHorizonS = 3600.0;

template <typename Seen>
StreamInput stream_input(bool present, const Seen& seen) {
  StreamInput in;
  in.present = present;
  in.last_message_s = seen.last_s;
  in.frozen = seen.frozen;
  in.blank = seen.blank;
  return in;
}

// Notes a message's values: frozen when they repeat the previous ones exactly (noise makes
// that impossible for a working sensor), blank when none is finite.
template <typename Seen>
void see(Seen& seen, double t_s, const std::vector<float>& values) {
  seen.last_s = t_s;
  seen.frozen = !seen.previous.empty() && values == seen.previous;
  seen.blank = std::none_of(values.begin(), values.end(), [](float v) { return std::isfinite(v); });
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

}  // namespace

void ClosedLoop::note_messages(const SensorMessages& m) {
  const Eigen::Index ns = m.lidar.stamp_s.size();
  if (ns > 0) {
    std::vector<float> row(size_t(m.lidar.range_m.cols()));
    for (Eigen::Index k = 0; k < m.lidar.range_m.cols(); ++k)
      row[size_t(k)] = m.lidar.range_m(ns - 1, k);
    see(lidar_seen_, m.lidar.stamp_s[ns - 1], row);
  }
  if (!m.imu.empty() && m.imu[0].stamp_s.size() > 0) {
    const ImuReadings& imu = m.imu[0];
    const Eigen::Index k = imu.stamp_s.size() - 1;
    see(imu_seen_, imu.stamp_s[k],
        {float(imu.gyro_rps(k, 0)), float(imu.gyro_rps(k, 1)), float(imu.gyro_rps(k, 2)),
         float(imu.accel_mps2(k, 0)), float(imu.accel_mps2(k, 1)), float(imu.accel_mps2(k, 2))});
  }
  // A rangefinder reads NaN beyond its range (a high vault, the floor below the minimum):
  // normal, so never blank; a repeated finite value is frozen.
  for (auto [readings, seen] : {std::pair{&m.range_down, &down_seen_}, {&m.range_up, &up_seen_}}) {
    const Eigen::Index k = readings->stamp_s.size() - 1;
    if (k < 0) continue;
    see(*seen, readings->stamp_s[k], {float(readings->range_m[k])});
    seen->blank = false;
  }
  const Eigen::Index nd = m.depth.stamp_s.size();
  if (nd > 0) {
    std::vector<float> image(size_t(m.depth.depth_m.cols()));
    for (Eigen::Index k = 0; k < m.depth.depth_m.cols(); ++k)
      image[size_t(k)] = m.depth.depth_m(nd - 1, k);
    see(depth_seen_, m.depth.stamp_s[nd - 1], image);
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
  // The estimate: propagated at IMU rate by the navigator, corrected by the fused state.
  const InertialNavigator& nav = localizer_.global().navigator();
  in.estimate_time_s = nav.initialized() ? nav.t_s() : t0_s_;
  in.estimate_valid = e.p_world.allFinite() && e.v_world.allFinite() &&
                      e.q_world_body.coeffs().allFinite() && e.omega_body.allFinite();
  const auto& mcl = localizer_.global().estimates();
  if (!mcl.empty()) {
    const MclStatus s = mcl.back().mcl.status;
    in.mcl = s == MclStatus::kLost        ? MclHealth::kLost
             : s == MclStatus::kSearching ? MclHealth::kAmbiguous
                                          : MclHealth::kOk;
  }
  for (auto it = localizer_.local().rbegin();
       it != localizer_.local().rend() && it->status == LocalStatus::kRejected; ++it)
    ++in.icp_rejected_run;
  if (!localizer_.fused().empty()) {
    const FusedEstimate& f = localizer_.fused().back();
    in.position_cov_trace_m2 = f.covariance.topLeftCorner<3, 3>().trace();
    if (!mcl.empty() && mcl.back().mcl.status == MclStatus::kConverged)
      in.mcl_fused_disagreement_m = (mcl.back().mcl.pose.p - f.pose.p).head<2>().norm();
  }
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
  in.throttle = c.thrust_n / max_thrust_n;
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
  const SafetyStatus& status = safety_.step(t_s_, safety_inputs(estimate));
  pending_command_ = OperatorCommand::kNone;
  switched_ = false;
  touchdown_now_ = false;
  if (status.action == reaction_ || status.action < SafetyAction::kHold) return false;
  react(status.action);
  return true;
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

// A reaction replaces what the vehicle flies. Hold and terminate hover where the reference is;
// return flies the desired trajectory flown so far backwards and lands at its start; land
// descends in place through the floor until the touchdown; a failsafe landing flies level
// without position feedback; disarm stops the motors.
void ClosedLoop::react(SafetyAction action) {
  reaction_ = action;
  const double yaw = reference_.heading_rad;
  const double floor_map = params_.floor_height_world_m - params_.map_origin_world_m.z();
  const double bottom = (std::isfinite(floor_map) ? floor_map : rest_z_map_) - 0.3;
  const double land_speed = params_.safety.land_speed_mps;
  switch (action) {
    case SafetyAction::kHold:
    case SafetyAction::kTerminateTrajectory:
      replace_desired(constant_trajectory(t_s_, reference_.p_world, yaw));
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
        mission_.interpolate(back, p, v, a, y);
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
    case SafetyAction::kLand:
    case SafetyAction::kFailsafeLand:
      // (The failsafe landing's descent is the record's desired path and the touchdown's cue;
      // the controller flies it level, without position feedback.)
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

}  // namespace dronument
