// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/dynamics/multirotor.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {

namespace {

// The integrated state as one vector: p (3), v (3), q (w, x, y, z), omega (3), rotor speeds.
constexpr int kP = 0, kV = 3, kQ = 6, kW = 10, kR = 13;
using X = Eigen::Matrix<double, kR + kMaxRotors, 1>;

struct Loads {
  Vec3 force_body = Vec3::Zero();
  Vec3 torque_body = Vec3::Zero();
  std::array<double, kMaxRotors> thrust_n{};
};

// Everything the derivative needs besides the state.
struct Model {
  const MultirotorParams& p;
  const RotorPositions& r_body;
  const RotorVector& spin;
  const Vec3& inertia_inv;
  const RotorVector& command;
  const Vec3& wind_world;
  double floor_m;
  const RotorVector& efficiency;
};

// Cheeseman and Bennett (1955): T / T_inf = 1 / (1 - (R / 4 z)^2), clipped.
double ground_effect_gain(const MultirotorParams& p, double height_m) {
  const double ratio = p.propeller_radius_m / (4.0 * height_m);
  if (!(height_m > 0.0) || ratio * ratio >= 1.0 - 1.0 / p.ground_effect_max_gain) {
    return p.ground_effect_max_gain;
  }
  return 1.0 / (1.0 - ratio * ratio);
}

Loads loads(const Model& m, const Vec3& p_world, const Vec3& v_world,
            const Eigen::Matrix3d& R_world_body, const Vec3& omega_body, const double* speed) {
  const MultirotorParams& p = m.p;
  const Vec3 v_air_body = R_world_body.transpose() * (v_world - m.wind_world);
  const bool floor = std::isfinite(m.floor_m);
  Loads out;
  for (int i = 0; i < p.rotor_count; ++i) {
    const Vec3 r = m.r_body.row(i).transpose();
    double thrust = m.efficiency[i] * p.thrust_coefficient_n_per_rad2_s2 * speed[i] * speed[i];
    if (floor) {
      const double height = p_world.z() + R_world_body.row(2).dot(r) - m.floor_m;
      thrust *= ground_effect_gain(p, height);
    }
    // Rotor (H-force) drag against the in-plane air velocity at the rotor hub.
    const Vec3 v_rotor = v_air_body + omega_body.cross(r);
    const double k = p.rotor_drag_n_s_per_m_rad * speed[i];
    const Vec3 f(-k * v_rotor.x(), -k * v_rotor.y(), thrust);
    out.force_body += f;
    out.torque_body += r.cross(f);
    out.torque_body.z() -= m.spin[i] * p.torque_coefficient_m * thrust;
    out.thrust_n[size_t(i)] = thrust;
  }
  out.force_body -= p.body_drag_linear_n_s_per_m.cwiseProduct(v_air_body) +
                    p.body_drag_quadratic_n_s2_per_m2.cwiseProduct(
                        v_air_body.cwiseAbs().cwiseProduct(v_air_body));
  return out;
}

Eigen::Quaterniond quaternion(const X& x) {
  return Eigen::Quaterniond(x[kQ], x[kQ + 1], x[kQ + 2], x[kQ + 3]);
}

X derivative(const Model& m, const X& x) {
  const MultirotorParams& p = m.p;
  const Eigen::Quaterniond q = quaternion(x);
  const Eigen::Matrix3d R = q.normalized().toRotationMatrix();
  const Vec3 v = x.segment<3>(kV), w = x.segment<3>(kW);
  const Loads f = loads(m, x.segment<3>(kP), v, R, w, x.data() + kR);
  X dx = X::Zero();
  dx.segment<3>(kP) = v;
  dx.segment<3>(kV) = R * f.force_body / p.mass_kg;
  dx[kV + 2] -= p.gravity_mps2;
  // q_dot = q * (0, omega) / 2
  dx[kQ] = -0.5 * (q.x() * w.x() + q.y() * w.y() + q.z() * w.z());
  dx[kQ + 1] = 0.5 * (q.w() * w.x() + q.y() * w.z() - q.z() * w.y());
  dx[kQ + 2] = 0.5 * (q.w() * w.y() + q.z() * w.x() - q.x() * w.z());
  dx[kQ + 3] = 0.5 * (q.w() * w.z() + q.x() * w.y() - q.y() * w.x());
  // Euler: J omega_dot = tau - omega x J omega
  const Vec3 Jw = p.inertia_body_kg_m2.cwiseProduct(w);
  dx.segment<3>(kW) = m.inertia_inv.cwiseProduct(f.torque_body - w.cross(Jw));
  const double rate = 1.0 / p.motor_time_constant_s;
  for (int i = 0; i < p.rotor_count; ++i) dx[kR + i] = rate * (m.command[i] - x[kR + i]);
  return dx;
}

X pack(const MultirotorState& s) {
  X x = X::Zero();
  x.segment<3>(kP) = s.p_world;
  x.segment<3>(kV) = s.v_world;
  x.segment<4>(kQ) << s.q_world_body.w(), s.q_world_body.x(), s.q_world_body.y(),
      s.q_world_body.z();
  x.segment<3>(kW) = s.omega_body;
  x.segment(kR, s.rotor_speed_rad_s.size()) = s.rotor_speed_rad_s;
  return x;
}

void unpack(const X& x, MultirotorState& s) {
  s.p_world = x.segment<3>(kP);
  s.v_world = x.segment<3>(kV);
  s.q_world_body = quaternion(x).normalized();
  s.omega_body = x.segment<3>(kW);
  s.rotor_speed_rad_s = x.segment(kR, s.rotor_speed_rad_s.size());
}

}  // namespace

Multirotor::Multirotor(const MultirotorParams& params) : params_(params) {
  validate(params_);
  r_body_ = dronument::rotor_positions_body(params_);
  spin_ = dronument::rotor_spins(params_);
  inertia_inv_ = params_.inertia_body_kg_m2.cwiseInverse();
  state_.rotor_speed_rad_s =
      RotorVector::Constant(params_.rotor_count, params_.min_rotor_speed_rad_s);
  command_ = state_.rotor_speed_rad_s;
  efficiency_ = RotorVector::Ones(params_.rotor_count);
}

void Multirotor::set_rotor_efficiency(int rotor, double efficiency) {
  require(rotor >= 0 && rotor < params_.rotor_count, [&] {
    return "rotor " + std::to_string(rotor) + " out of range: the vehicle has " +
           std::to_string(params_.rotor_count) + " rotors";
  });
  require(efficiency >= 0.0 && efficiency <= 1.0, "rotor efficiency must be in [0, 1]");
  efficiency_[rotor] = efficiency;
}

void Multirotor::set_state(const MultirotorState& s) {
  require(s.rotor_speed_rad_s.size() == params_.rotor_count, [&] {
    return "state has " + std::to_string(s.rotor_speed_rad_s.size()) +
           " rotor speeds, the vehicle has " + std::to_string(params_.rotor_count) + " rotors";
  });
  require(s.p_world.allFinite() && s.v_world.allFinite() && s.omega_body.allFinite() &&
              s.q_world_body.coeffs().allFinite() && s.rotor_speed_rad_s.allFinite(),
          "state has a non-finite value (NaN or inf)");
  require(s.q_world_body.norm() > 1e-9, "q_world_body must be a non-zero quaternion");
  require((s.rotor_speed_rad_s.array() >= 0.0).all(), "rotor speeds must be non-negative");
  state_ = s;
  state_.q_world_body.normalize();
  on_floor_ = false;
  touchdown_speed_mps_ = 0.0;
}

RotorVector Multirotor::hover_command() const {
  return RotorVector::Constant(params_.rotor_count, hover_rotor_speed_rad_s(params_));
}

void Multirotor::step(double dt_s, const RotorVector& cmd, const Vec3& wind_world_mps,
                      double floor_height_m) {
  require(dt_s > 0.0 && std::isfinite(dt_s), "dt_s must be a positive finite number of seconds");
  require(cmd.size() == params_.rotor_count, [&] {
    return "expected " + std::to_string(params_.rotor_count) + " rotor commands, got " +
           std::to_string(cmd.size());
  });
  require(cmd.allFinite(), "rotor commands have a non-finite value (NaN or inf)");
  require(wind_world_mps.allFinite(), "wind_world_mps has a non-finite value (NaN or inf)");
  require(!std::isnan(floor_height_m) && floor_height_m != HUGE_VAL,
          "floor_height_m must be finite or -inf (no floor)");
  // Near the floor, what the last sample of the motion showed (the state, its acceleration):
  // the floor's impulses are what the step changed beyond the samples at its two ends.
  const double rest_z = floor_height_m + params_.rest_height_m;
  near_floor_ = std::isfinite(floor_height_m) &&
                (on_floor_ || state_.p_world.z() - rest_z < 1.0 + std::abs(state_.v_world.z()));
  if (near_floor_) {
    step_start_ = state_;
    // A vehicle set down at rest height stands on the floor before its first step.
    const bool flagged = on_floor_;
    on_floor_ = on_floor_ || state_.p_world.z() <= rest_z;
    a_step_start_world_ = outputs().a_world_mps2;
    on_floor_ = flagged;
  }
  command_ = cmd.cwiseMax(params_.min_rotor_speed_rad_s).cwiseMin(params_.max_rotor_speed_rad_s);
  wind_world_ = wind_world_mps;
  floor_height_m_ = floor_height_m;
  const Model m{params_,  r_body_,     spin_,           inertia_inv_,
                command_, wind_world_, floor_height_m_, efficiency_};
  const X x = pack(state_);
  const X k1 = derivative(m, x);
  const X k2 = derivative(m, x + 0.5 * dt_s * k1);
  const X k3 = derivative(m, x + 0.5 * dt_s * k2);
  const X k4 = derivative(m, x + dt_s * k3);
  unpack(x + dt_s / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4), state_);
  time_s_ += dt_s;
  apply_floor(dt_s);
}

void Multirotor::apply_floor(double dt_s) {
  touchdown_speed_mps_ = 0.0;
  floor_dv_world_mps_.setZero();
  floor_dtheta_body_rad_.setZero();
  const double rest_z = floor_height_m_ + params_.rest_height_m;
  if (!std::isfinite(floor_height_m_) || state_.p_world.z() > rest_z) {
    on_floor_ = false;
    return;
  }
  if (!on_floor_) touchdown_speed_mps_ = std::max(0.0, -state_.v_world.z());
  on_floor_ = true;
  state_.p_world.z() = rest_z;
  state_.v_world.z() = std::max(0.0, state_.v_world.z());
  // The legs hold the airframe level: keep the heading, drop roll, pitch and their rates.
  const Eigen::Matrix3d R_tilted = state_.q_world_body.toRotationMatrix();
  state_.q_world_body =
      Eigen::AngleAxisd(std::atan2(R_tilted(1, 0), R_tilted(0, 0)), Vec3::UnitZ());
  state_.omega_body.x() = state_.omega_body.y() = 0.0;
  // Coulomb friction brakes sliding with the weight the rotors do not carry.
  const Model m{params_,  r_body_,     spin_,           inertia_inv_,
                command_, wind_world_, floor_height_m_, efficiency_};
  const Eigen::Matrix3d R = state_.q_world_body.toRotationMatrix();
  const Loads f = loads(m, state_.p_world, state_.v_world, R, state_.omega_body,
                        state_.rotor_speed_rad_s.data());
  const double normal_n =
      std::max(0.0, params_.mass_kg * params_.gravity_mps2 - (R * f.force_body).z());
  Vec3& v = state_.v_world;
  const double speed = std::hypot(v.x(), v.y());
  const double brake = params_.floor_friction * normal_n / params_.mass_kg * dt_s;
  const double keep = speed > brake ? (speed - brake) / speed : 0.0;
  v.x() *= keep;
  v.y() *= keep;
  // The impulses: what the step changed (the descent speed stopped at touchdown, friction, the
  // levelling) beyond what the motion's samples at the step's two ends carry between them.
  // Torques that tip the airframe within a step and the legs that set it back cancel out: an
  // IMU on the floor feels neither.
  if (!near_floor_) return;  // a first step already below the floor: nothing to compare with
  const Vec3 a_end = outputs().a_world_mps2;
  floor_dv_world_mps_ = (v - step_start_.v_world) - 0.5 * dt_s * (a_step_start_world_ + a_end);
  const Eigen::AngleAxisd turned(step_start_.q_world_body.toRotationMatrix().transpose() * R);
  floor_dtheta_body_rad_ =
      turned.angle() * turned.axis() - 0.5 * dt_s * (step_start_.omega_body + state_.omega_body);
}

MultirotorOutputs Multirotor::outputs() const {
  const Model m{params_,  r_body_,     spin_,           inertia_inv_,
                command_, wind_world_, floor_height_m_, efficiency_};
  const Eigen::Matrix3d R = state_.q_world_body.toRotationMatrix();
  const Loads f = loads(m, state_.p_world, state_.v_world, R, state_.omega_body,
                        state_.rotor_speed_rad_s.data());
  MultirotorOutputs out;
  out.force_body_n = f.force_body;
  out.torque_body_nm = f.torque_body;
  out.a_world_mps2 = R * f.force_body / params_.mass_kg - params_.gravity_mps2 * Vec3::UnitZ();
  if (on_floor_ && out.a_world_mps2.z() < 0.0) {  // the floor pushes back
    out.force_body_n += R.transpose() * Vec3(0.0, 0.0, -out.a_world_mps2.z() * params_.mass_kg);
    out.a_world_mps2.z() = 0.0;
  }
  out.specific_force_body_mps2 = out.force_body_n / params_.mass_kg;
  out.rotor_thrust_n.resize(params_.rotor_count);
  for (int i = 0; i < params_.rotor_count; ++i) {
    out.rotor_thrust_n[i] = f.thrust_n[size_t(i)];
    out.mechanical_power_w +=
        params_.torque_coefficient_m * f.thrust_n[size_t(i)] * state_.rotor_speed_rad_s[i];
  }
  out.electrical_power_w = out.mechanical_power_w / params_.power_efficiency;
  return out;
}

}  // namespace dronument
