// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/loop/closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "dronument/core/check.hpp"
#include "dronument/estimation/so3.hpp"

namespace dronument {
namespace {

bool finite(const StateEstimate& e) {
  return e.p_world.allFinite() && e.v_world.allFinite() && e.omega_body.allFinite() &&
         e.q_world_body.coeffs().allFinite();
}

// The estimate the controllers read, made of the localizer's outputs alone (map frame):
// position and heading from the latest fused state (its position carried to `t_s` with the
// navigator's velocity, at most one IMU period), velocity and attitude from the inertial
// navigator (the attitude turned to the fused heading), body rates from the latest mean gyro
// reading minus the navigator's gyro bias. Nothing of the true state is in scope here.
StateEstimate estimate_from(const Localizer& localizer, const Vec3& gyro_mean, double t_s,
                            const StateEstimate& before) {
  const InertialNavigator& nav = localizer.global().navigator();
  if (!nav.initialized()) return before;
  StateEstimate e;
  Vec3 p = nav.p_world();
  double yaw = nav.yaw_rad();
  if (!localizer.fused().empty()) {
    const FusedEstimate& f = localizer.fused().back();
    p = f.pose.p + nav.v_world() * std::max(0.0, t_s - f.t_s);
    yaw = f.pose.yaw;
  }
  e.p_world = p;
  e.v_world = nav.v_world();
  const Mat3 R = rot_z(yaw - nav.yaw_rad()) * nav.R_world_body();
  e.q_world_body = Eigen::Quaterniond(R).normalized();
  e.omega_body = gyro_mean - nav.gyro_bias();
  return e;
}

MultirotorState start_state(const Trajectory& desired, const ClosedLoopParams& params) {
  Vec3 p_map, v, a;
  double yaw = 0.0;
  desired.interpolate(desired.t_begin(), p_map, v, a, yaw);
  MultirotorState s;
  s.p_world = p_map + params.map_origin_world_m;
  s.q_world_body = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Vec3::UnitZ()));
  const double rest_z = params.floor_height_world_m + params.vehicle.rest_height_m;
  const bool on_floor = s.p_world.z() <= rest_z + 0.05;
  if (on_floor) s.p_world.z() = rest_z;
  const double spin =
      on_floor ? params.vehicle.min_rotor_speed_rad_s : hover_rotor_speed_rad_s(params.vehicle);
  s.rotor_speed_rad_s = RotorVector::Constant(params.vehicle.rotor_count, spin);
  return s;
}

}  // namespace

void validate(const ClosedLoopParams& p) {
  require(p.dt_s > 0.0 && std::isfinite(p.dt_s), "ClosedLoopParams.dt_s must be positive");
  require(p.control_every >= 1, "ClosedLoopParams.control_every must be at least 1");
  require(p.map_origin_world_m.allFinite(), "ClosedLoopParams.map_origin_world_m must be finite");
  require(!std::isnan(p.floor_height_world_m) && p.floor_height_world_m < 1e300,
          "ClosedLoopParams.floor_height_world_m must be finite or -inf");
  require(p.takeoff_sigma.allFinite() && (p.takeoff_sigma.array() > 0.0).all(),
          "ClosedLoopParams.takeoff_sigma must be four positive values");
  require(p.takeoff_particles >= 1, "ClosedLoopParams.takeoff_particles must be at least 1");
  require(p.history_horizon_s > 0.0, "ClosedLoopParams.history_horizon_s must be positive");
  validate(p.vehicle);
  validate(p.so3);
  validate(p.rate);
  validate(p.tracker);
  const double period_s = p.dt_s * p.control_every;
  require(std::abs(p.tracker.control_period_s - period_s) <= 1e-9 * period_s, [&] {
    return "ClosedLoopParams.tracker.control_period_s (" +
           std::to_string(p.tracker.control_period_s) + " s) must equal dt_s * control_every (" +
           std::to_string(period_s) + " s)";
  });
  require(p.touchdown_thrust_fraction > 0.0 && p.touchdown_thrust_fraction < 1.0,
          "ClosedLoopParams.touchdown_thrust_fraction must be in (0, 1)");
  require(p.touchdown_time_s > 0.0 && std::isfinite(p.touchdown_time_s),
          "ClosedLoopParams.touchdown_time_s must be positive");
  validate(p.safety);
  require(p.failsafe_descent_mps > 0.0 && p.failsafe_gain_n_s_per_m > 0.0,
          "ClosedLoopParams.failsafe_descent_mps and failsafe_gain_n_s_per_m must be positive");
  require(p.failsafe_damping_per_s >= 0.0 && std::isfinite(p.failsafe_damping_per_s),
          "ClosedLoopParams.failsafe_damping_per_s must be finite and >= 0");
}

namespace {

// The supervisor's stream timeouts no shorter than 2.5 periods of each stream's rate (a 3 Hz
// depth camera is not late after 0.2 s) ...
SafetyParams loop_safety(const ClosedLoopParams& p) {
  SafetyParams s = p.safety;
  // ... and their rate floors no higher than half each stream's rate (a 3 Hz depth camera is
  // not slow, a 100 Hz IMU counted over a second may show 99).
  auto widen = [](StreamCheck& check, double rate_hz) {
    if (rate_hz > 0.0) check.timeout_s = std::max(check.timeout_s, 2.5 / rate_hz);
    if (rate_hz > 0.0) check.min_rate_hz = std::min(check.min_rate_hz, 0.5 * rate_hz);
  };
  widen(s.lidar, p.sensors.lidar.rate_hz);
  widen(s.imu, p.sensors.imu.rate_hz);
  widen(s.range_down, p.sensors.range_down.rate_hz);
  widen(s.range_up, p.sensors.range_up.rate_hz);
  widen(s.depth, p.sensors.depth.rate_hz);
  return s;
}

std::unique_ptr<ReferenceTracker> make_stage(const Trajectory& desired,
                                             const ClosedLoopParams& params) {
  if (params.reference_stage == ReferenceStage::kDirect)
    return std::make_unique<DirectReference>(desired);
  return std::make_unique<MpcReference>(desired, params.tracker);
}

}  // namespace

ClosedLoop::ClosedLoop(const World& world, std::vector<Walker> walkers, Dust dust,
                       const OccupancyMap& map, const PointsRef& points_map,
                       const Trajectory& desired_map, const ClosedLoopParams& params, uint64_t seed,
                       std::unique_ptr<ReferenceTracker> tracker)
    : params_((validate(params), params)),
      desired_(desired_map),
      mission_(desired_map),
      scene_(world, std::move(walkers), dust),
      vehicle_(params.vehicle),
      contact_(world, params.vehicle),
      wind_(params.wind),
      history_(params.history_horizon_s),
      sensors_(scene_, params.sensors, seed, desired_map.t_begin()),
      localizer_(map, points_map, params.pipeline, seed),
      control_(params.so3, params.rate, params.vehicle, params.control_every),
      tracker_(tracker ? std::move(tracker) : make_stage(desired_map, params_)),
      map_(map),
      safety_(loop_safety(params)),
      battery_(params.battery),
      t0_s_(desired_map.t_begin()),
      t_s_(desired_map.t_begin()),
      rest_z_map_(params.floor_height_world_m + params.vehicle.rest_height_m -
                  params.map_origin_world_m.z()) {
  if (params_.sensors.depth.rate_hz > 0.0)
    depth_rays_body_ = depth_pixel_rays_body(params_.sensors.depth, &depth_axial_);
  const MultirotorState start = start_state(desired_, params_);
  vehicle_.set_state(start);
  if (start.rotor_speed_rad_s[0] == params_.vehicle.min_rotor_speed_rad_s)
    phase_ = FlightPhase::kGrounded;
  const Vec3 p_map = start.p_world - params_.map_origin_world_m;
  takeoff_map_ = p_map;
  mode_seen_ = params_.safety.initial_mode;
  for (StreamSeen* seen : {&lidar_seen_, &imu_seen_, &down_seen_, &up_seen_, &depth_seen_})
    seen->last_s = t0_s_;  // every stream starts with the flight
  const double yaw = yaw_of(start.q_world_body.toRotationMatrix());
  localizer_.set_initial_pose(Pose4{p_map, yaw}, params_.takeoff_sigma, params_.takeoff_particles);
  estimate_map_.p_world = p_map;  // the known takeoff pose, until the first IMU reading
  estimate_map_.q_world_body = start.q_world_body;
  // At rest by construction (the floor's reaction shows only once the dynamics have stepped).
  const Vec3 g_up(0.0, 0.0, params_.vehicle.gravity_mps2);
  history_.append(t_s_, start.p_world, Vec3::Zero(), Vec3::Zero(), start.q_world_body, Vec3::Zero(),
                  start.q_world_body.conjugate() * g_up);
}

MultirotorOutputs ClosedLoop::append_state() {
  const MultirotorState& s = vehicle_.state();
  const MultirotorOutputs out = vehicle_.outputs();
  history_.append(t_s_, s.p_world, s.v_world, out.a_world_mps2, s.q_world_body, s.omega_body,
                  out.specific_force_body_mps2, vehicle_.floor_dv_world_mps(),
                  vehicle_.floor_dtheta_body_rad());
  return out;
}

bool ClosedLoop::step() {
  if (end_ != FlightEnd::kFlying) return false;
  const bool control_tick = steps_ % params_.control_every == 0;
  if (control_tick && phase_ == FlightPhase::kGrounded) watch_takeoff();
  // (1) The controllers and the supervisor see the estimate (and what is made from it) only.
  if (!faults_.empty()) apply_faults();
  StateEstimate estimate = estimate_map_;
  if (fault_) fault_(t_s_, estimate);
  if (!faults_.empty()) fault_estimate(estimate);
  if (control_tick) {
    // The supervisor judges the reference this period's controller tracks; a reaction it
    // orders replaces the stage, whose reference is then flown at once.
    reference_ = tracker_->track(t_s_, estimate_map_);
    if (params_.supervise && supervise(estimate)) reference_ = tracker_->track(t_s_, estimate_map_);
  }
  FlightControlOutput out;
  const RotorVector idle =
      RotorVector::Constant(params_.vehicle.rotor_count, params_.vehicle.min_rotor_speed_rad_s);
  if (reaction_ == SafetyAction::kDisarm) {
    out.rotor_speed_cmd_rad_s = RotorVector::Zero(params_.vehicle.rotor_count);
  } else if (phase_ == FlightPhase::kGrounded) {
    out.rotor_speed_cmd_rad_s = idle;
    out.status = finite(estimate) ? ControlStatus::kOk : ControlStatus::kInvalidInput;
  } else if (reaction_ == SafetyAction::kFailsafeLand) {
    out = failsafe_command(estimate, params_.failsafe_descent_mps);
  } else if (reaction_ == SafetyAction::kLand && landing_held_) {
    out = failsafe_command(estimate, 0.0);
  } else {
    out = control_.step(estimate, reference_, params_.dt_s);
  }
  if (control_tick) {
    record(estimate, out);
    if (phase_ == FlightPhase::kFlying) watch_touchdown();
    records_.back().phase = phase_;  // the touchdown's record shows the landed vehicle
  }
  if (end_ == FlightEnd::kTouchdown) out.rotor_speed_cmd_rad_s.setZero();
  // (2) The vehicle flies in the world frame.
  const Vec3 air = wind_.at(vehicle_.state().p_world);
  vehicle_.step(params_.dt_s, out.rotor_speed_cmd_rad_s, air, params_.floor_height_world_m);
  wind_.advance(params_.dt_s);
  ++steps_;
  t_s_ = t0_s_ + double(steps_) * params_.dt_s;
  if ((collision_ = contact_.check(vehicle_, params_.floor_height_world_m))) {
    collision_->t_s = t_s_;
    end_ = FlightEnd::kCollision;
    return false;
  }
  if (end_ == FlightEnd::kTouchdown) return false;
  if (reaction_ == SafetyAction::kDisarm && vehicle_.on_floor()) {
    end_ = FlightEnd::kDisarmed;
    phase_ = FlightPhase::kLanded;
    return false;
  }
  // (3)-(5) Sensors on the flown states, the localizer on their messages, the next estimate.
  const MultirotorOutputs outputs = append_state();
  battery_.step(outputs.electrical_power_w, params_.dt_s);
  SensorMessages messages = sensors_.poll(history_, t_s_);
  if (message_fault_) message_fault_(t_s_, messages);
  if (!faults_.empty()) stream_faults_.apply(faults_, t_s_, messages);
  note_messages(messages);
  // A stream seen frozen or blank is not fed to the localizer (its values are not the world).
  if (lidar_seen_.frozen || lidar_seen_.blank) {
    messages.lidar.stamp_s.resize(0);
    messages.lidar.range_m.resize(0, messages.lidar.range_m.cols());
  }
  for (auto [readings, seen] :
       {std::pair{&messages.range_down, &down_seen_}, {&messages.range_up, &up_seen_}}) {
    if (seen->frozen) readings->stamp_s.resize(0), readings->range_m.resize(0);
  }
  feed(messages);
  if (!faults_.empty()) apply_false_fixes();
  estimate_map_ = estimate_from(localizer_, gyro_mean_, t_s_, estimate_map_);
  return true;
}

void ClosedLoop::run_until(double t_s) {
  require(std::isfinite(t_s), "run_until: t_s must be finite");
  while (t_s_ < t_s - 0.5 * params_.dt_s && step()) {
  }
}

// The messages in time order; at equal times IMUs, then the down and up rangefinders, then
// scans (as the localizer's stream feeders order them). The IMUs share one clock and their
// readings are averaged, as the navigator expects.
void ClosedLoop::feed(const SensorMessages& m) {
  const double inf = std::numeric_limits<double>::infinity();
  const Eigen::Index ni = m.imu.empty() ? 0 : m.imu[0].stamp_s.size();
  const Eigen::Index nd = m.range_down.stamp_s.size(), nu = m.range_up.stamp_s.size();
  const Eigen::Index ns = m.lidar.stamp_s.size();
  Eigen::Index i = 0, d = 0, u = 0, s = 0;
  std::vector<float> row(size_t(m.lidar.range_m.cols()));
  while (i < ni || d < nd || u < nu || s < ns) {
    const double ti = i < ni ? m.imu[0].stamp_s[i] : inf;
    const double td = d < nd ? m.range_down.stamp_s[d] : inf;
    const double tu = u < nu ? m.range_up.stamp_s[u] : inf;
    const double ts = s < ns ? m.lidar.stamp_s[s] : inf;
    const double t = std::min({ti, td, tu, ts});
    if (ti == t) {
      Vec3 gyro = Vec3::Zero(), accel = Vec3::Zero();
      for (const ImuReadings& imu : m.imu) {
        gyro += imu.gyro_rps.row(i).transpose();
        accel += imu.accel_mps2.row(i).transpose();
      }
      gyro_mean_ = gyro / double(m.imu.size());
      localizer_.add_imu(ti, gyro_mean_, accel / double(m.imu.size()));
      ++i;
    } else if (td == t) {
      localizer_.add_range(td, false, m.range_down.range_m[d++]);
    } else if (tu == t) {
      localizer_.add_range(tu, true, m.range_up.range_m[u++]);
    } else {
      for (Eigen::Index k = 0; k < m.lidar.range_m.cols(); ++k)
        row[size_t(k)] = m.lidar.range_m(s, k);
      localizer_.add_scan(ts, row, m.lidar.angle_min_rad, m.lidar.angle_increment_rad,
                          m.lidar.time_increment_s);
      ++s;
    }
  }
}

void ClosedLoop::record(const StateEstimate& estimate, const FlightControlOutput& out) {
  ClosedLoopRecord r;
  r.t_s = t_s_;
  const MultirotorState& truth = vehicle_.state();  // evaluation only
  r.p_true_map = truth.p_world - params_.map_origin_world_m;
  r.v_true = truth.v_world;
  r.yaw_true_rad = yaw_of(truth.q_world_body.toRotationMatrix());
  r.p_est_map = estimate.p_world;
  r.v_est = estimate.v_world;
  r.yaw_est_rad = yaw_of(estimate.q_world_body.toRotationMatrix());
  r.estimate_valid = finite(estimate);
  Vec3 v, a;
  desired_.interpolate(t_s_, r.p_des_map, v, a, r.yaw_des_rad);
  r.yaw_des_rad = wrap_angle(r.yaw_des_rad);
  r.p_ref_map = reference_.p_world;
  r.v_ref = reference_.v_world;
  r.a_ref = reference_.a_world;
  r.j_ref = reference_.j_world;
  r.yaw_ref_rad = wrap_angle(reference_.heading_rad);
  const So3Command& command = control_.last_command();
  r.thrust_cmd_n = command.thrust_n;
  r.tilt_des_rad = command.tilt_des_rad;
  r.omega_cmd_body_rad_s = command.omega_body_rad_s;
  const Vec3 z_body = truth.q_world_body * Vec3::UnitZ();
  r.tilt_true_rad = std::acos(std::clamp(z_body.z(), -1.0, 1.0));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r.rotor_speed_cmd_rad_s.setConstant(nan);
  r.rotor_speed_cmd_rad_s.head(out.rotor_speed_cmd_rad_s.size()) = out.rotor_speed_cmd_rad_s;
  r.rotor_speed_rad_s.setConstant(nan);
  r.rotor_speed_rad_s.head(truth.rotor_speed_rad_s.size()) = truth.rotor_speed_rad_s;
  if (const TrackerOutput* mpc = tracker_->last_output()) {
    r.tracker_status = mpc->status;
    for (int a = 0; a < kTrackerAxes; ++a) {
      r.tracker_iterations += mpc->iterations[size_t(a)];
      r.tracker_solve_s += mpc->solve_time_s[size_t(a)];
    }
    HorizonSamples h(mpc->horizon.rows(), kTrackerAxes);
    for (int a = 0; a < kTrackerAxes; ++a) h.col(a) = mpc->horizon.col(kChainOrder * a);
    horizons_.push_back(std::move(h));
  } else {
    horizons_.emplace_back();
  }
  r.control_status = out.status;
  r.tilt_limited = out.tilt_limited;
  r.thrust_limited = out.thrust_limited;
  r.mixer_saturated = out.mixer_saturated;
  r.fused_status =
      localizer_.fused().empty() ? FusedStatus::kUninitialized : localizer_.fused().back().status;
  r.phase = phase_;
  r.safety_action = params_.supervise ? safety_.status().action : SafetyAction::kNone;
  r.safety_state = params_.supervise ? safety_.status().state : SafetyState::kNominal;
  if (params_.supervise) {
    r.safety_demanded = safety_.status().demanded;
    for (const SafetyCause& c : safety_.status().causes) r.safety_checks |= 1u << int(c.check);
    r.obstacle_distance_m = obstacle_m_;
    r.stopping_distance_m = stopping_m_;
    r.mcl_disagreement_m = disagreement_m_;
  }
  r.battery_soc = battery_.status().state_of_charge;
  records_.push_back(r);
}

// Waiting on the floor until the desired trajectory rises above resting height; then the
// controllers start from a clean state and the reference stage from the estimate.
void ClosedLoop::watch_takeoff() {
  Vec3 p, v, a;
  double yaw = 0.0;
  desired_.interpolate(t_s_, p, v, a, yaw);
  if (p.z() <= rest_z_map_ + 1e-3) {
    tracker_->restart();  // the virtual vehicle waits where the estimate is
    return;
  }
  phase_ = FlightPhase::kFlying;
  control_.reset();
  tracker_->restart();
  switched_ = true;
}

// The control manager's rule: on a landing reference, the floor carries part of the weight, so
// the controller commands less thrust than hovering needs; a long enough run of that is the
// touchdown. Reads the desired trajectory and the command only, never the true state.
void ClosedLoop::watch_touchdown() {
  const ClosedLoopRecord& r = records_.back();
  if (r.p_des_map.z() > rest_z_map_ + 0.2) airborne_ = true;
  const bool landing = airborne_ && r.p_des_map.z() <= rest_z_map_;
  const double weight_n = params_.vehicle.mass_kg * params_.vehicle.gravity_mps2;
  const bool light = landing && r.control_status == ControlStatus::kOk &&
                     r.thrust_cmd_n < params_.touchdown_thrust_fraction * weight_n;
  if (!light) {
    light_since_s_ = std::nan("");
    return;
  }
  if (std::isnan(light_since_s_)) light_since_s_ = r.t_s;
  if (r.t_s - light_since_s_ >= params_.touchdown_time_s - 1e-9) {
    end_ = FlightEnd::kTouchdown;
    phase_ = FlightPhase::kLanded;
    touchdown_now_ = true;
    touchdown_t_s_ = r.t_s;
  }
}

}  // namespace dronument
