// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/control/so3_controller.hpp"

#include <algorithm>
#include <cmath>

#include "dronument/core/check.hpp"

namespace dronument {

namespace {

bool finite(const StateEstimate& s) {
  return s.p_world.allFinite() && s.v_world.allFinite() && s.omega_body.allFinite() &&
         s.q_world_body.coeffs().allFinite() && s.q_world_body.norm() > 1e-9;
}

bool finite(const TrackingReference& r) {
  return r.p_world.allFinite() && r.v_world.allFinite() && r.a_world.allFinite() &&
         r.j_world.allFinite() && std::isfinite(r.heading_rad) &&
         std::isfinite(r.heading_rate_rad_s);
}

Vec3 vee(const Eigen::Matrix3d& S) {
  return {S(2, 1), S(0, 2), S(1, 0)};
}

// Lee 2010, Eq. 10-11: e_R = vee(R_d^T R - R^T R_d) / 2 and the body rates that turn R towards
// R_d while following R_d's own angular velocity omega_d (expressed in R_d's frame).
Vec3 attitude_rates(const Eigen::Matrix3d& R, const Eigen::Matrix3d& R_d, const Vec3& omega_d,
                    double kq) {
  const Vec3 e_R = 0.5 * vee(R_d.transpose() * R - R.transpose() * R_d);
  return R.transpose() * R_d * omega_d - kq * e_R;
}

// The desired attitude: z_body along the thrust, x_body as close to the heading as it allows
// (Lee 2010, Section IV: b2d = b3d x b1c / |b3d x b1c|, b1d = b2d x b3d).
Eigen::Matrix3d desired_attitude(const Vec3& b3d, double heading_rad) {
  const Vec3 b1c(std::cos(heading_rad), std::sin(heading_rad), 0.0);
  const Vec3 b2d = b3d.cross(b1c).normalized();
  Eigen::Matrix3d R_d;
  R_d << b2d.cross(b3d), b2d, b3d;
  return R_d;
}

double heading_of(const Eigen::Matrix3d& R) {
  return std::atan2(R(1, 0), R(0, 0));
}

}  // namespace

void validate(const So3ControllerParams& p) {
  require(p.kp_per_s2.allFinite() && (p.kp_per_s2.array() > 0.0).all(),
          "kp_per_s2 must be three positive finite gains");
  require(p.kv_per_s.allFinite() && (p.kv_per_s.array() > 0.0).all(),
          "kv_per_s must be three positive finite gains");
  require_positive(p.kq_per_s, "kq_per_s");
  require(p.max_tilt_rad > 0.0 && p.max_tilt_rad < 0.5 * M_PI,
          "max_tilt_rad must be in (0, pi/2): a tilt of 90 deg carries no weight");
  require(p.throttle_limit > 0.0 && p.throttle_limit <= 1.0, "throttle_limit must be in (0, 1]");
}

So3Controller::So3Controller(const So3ControllerParams& params, const MultirotorParams& vehicle)
    : params_(params),
      mass_kg_(vehicle.mass_kg),
      gravity_mps2_(vehicle.gravity_mps2),
      max_thrust_n_(vehicle.rotor_count * vehicle.thrust_coefficient_n_per_rad2_s2 *
                    vehicle.max_rotor_speed_rad_s * vehicle.max_rotor_speed_rad_s) {
  validate(params_);
  validate(vehicle);
  drag_linear_n_s_per_m_ = vehicle.body_drag_linear_n_s_per_m;
  drag_quadratic_n_s2_per_m2_ = vehicle.body_drag_quadratic_n_s2_per_m2;
  rotor_drag_n_s_per_m_ =
      vehicle.rotor_count * vehicle.rotor_drag_n_s_per_m_rad * hover_rotor_speed_rad_s(vehicle);
  require(params_.throttle_limit * max_thrust_n_ > hover_thrust_n(),
          "the vehicle cannot hover below throttle_limit: raise it or the rotors' maximum speed");
}

So3Command So3Controller::update(const StateEstimate& s, const TrackingReference& r) const {
  if (!finite(s) || !finite(r)) return safe_command(s, r, ControlStatus::kInvalidInput);
  const So3ControllerParams& k = params_;
  // Lee 2010, Eq. 12 divided by the mass: the desired specific thrust.
  Vec3 a = -k.kp_per_s2.cwiseProduct(s.p_world - r.p_world) -
           k.kv_per_s.cwiseProduct(s.v_world - r.v_world) + gravity_mps2_ * Vec3::UnitZ();
  if (k.acceleration_feedforward) a += r.a_world;
  if (k.drag_feedforward) {
    const Vec3& v = r.v_world;
    Vec3 drag = drag_linear_n_s_per_m_.cwiseProduct(v) +
                drag_quadratic_n_s2_per_m2_.cwiseProduct(v.cwiseAbs().cwiseProduct(v));
    drag.head<2>() += rotor_drag_n_s_per_m_ * v.head<2>();
    a += drag / mass_kg_;
  }
  return from_acceleration(s, r, a);
}

So3Command So3Controller::from_acceleration(const StateEstimate& s, const TrackingReference& r,
                                            Vec3 a) const {
  const So3ControllerParams& k = params_;
  if (!(a.z() > 0.0)) return safe_command(s, r, ControlStatus::kUnreachableTilt);

  So3Command out;
  // Tilt first: scale the horizontal part, keep the vertical one.
  const double horizontal = a.head<2>().norm();
  const double horizontal_max = a.z() * std::tan(k.max_tilt_rad);
  if (horizontal > horizontal_max) {
    a.head<2>() *= horizontal_max / horizontal;
    out.tilt_limited = true;
  }
  // Then the throttle: the vertical part is kept as long as the cap allows, the horizontal gives.
  const double a_max = k.throttle_limit * max_thrust_n_ / mass_kg_;
  if (a.squaredNorm() > a_max * a_max) {
    if (a.z() >= a_max) {
      a = a_max * Vec3::UnitZ();
    } else {
      a.head<2>() *= std::sqrt(a_max * a_max - a.z() * a.z()) / a.head<2>().norm();
    }
    out.thrust_limited = true;
  }

  const double a_norm = a.norm();
  const Vec3 b3d = a / a_norm;
  const Eigen::Matrix3d R_d = desired_attitude(b3d, r.heading_rad);
  // Jerk feed-forward: d/dt of b3d = a / |a| with da/dt ~ j_ref gives the desired frame's
  // roll and pitch rates (b3d_dot = omega_y b1d - omega_x b2d); a saturated force has no such
  // derivative, so none is fed forward then.
  Vec3 omega_d(0.0, 0.0, r.heading_rate_rad_s * b3d.z());
  if (k.jerk_feedforward && !out.tilt_limited && !out.thrust_limited) {
    const Vec3 b3d_dot = (r.j_world - b3d * b3d.dot(r.j_world)) / a_norm;
    omega_d.x() = -R_d.col(1).dot(b3d_dot);
    omega_d.y() = R_d.col(0).dot(b3d_dot);
  }
  const Eigen::Matrix3d R = s.q_world_body.normalized().toRotationMatrix();
  out.omega_body_rad_s = attitude_rates(R, R_d, omega_d, k.kq_per_s);
  // Lee 2010, Eq. 15: the thrust is the desired force projected on the current z_body.
  out.thrust_n = std::max(0.0, mass_kg_ * a.dot(R.col(2)));
  out.q_world_body_des = Eigen::Quaterniond(R_d);
  out.a_thrust_world_mps2 = a;
  out.tilt_des_rad = std::acos(std::min(1.0, b3d.z()));
  return out;
}

So3Command So3Controller::safe_command(const StateEstimate& s, const TrackingReference& r,
                                       ControlStatus status) const {
  const bool attitude_known = s.q_world_body.coeffs().allFinite() && s.q_world_body.norm() > 1e-9;
  const Eigen::Matrix3d R =
      attitude_known ? s.q_world_body.normalized().toRotationMatrix() : Eigen::Matrix3d::Identity();
  double heading = attitude_known ? heading_of(R) : r.heading_rad;
  if (!std::isfinite(heading)) heading = 0.0;
  const Eigen::Matrix3d R_level = Eigen::AngleAxisd(heading, Vec3::UnitZ()).toRotationMatrix();
  So3Command out;
  out.status = status;
  out.thrust_n = std::min(hover_thrust_n(), params_.throttle_limit * max_thrust_n_);
  out.q_world_body_des = Eigen::Quaterniond(R_level);
  out.a_thrust_world_mps2 = gravity_mps2_ * Vec3::UnitZ();
  // Level out when the attitude is finite; otherwise hold the body still.
  if (attitude_known) {
    out.omega_body_rad_s = attitude_rates(R, R_level, Vec3::Zero(), params_.kq_per_s);
  }
  return out;
}

So3Command So3Controller::accelerate(const StateEstimate& s, const Vec3& a_world_mps2,
                                     double heading_rad) const {
  const bool attitude_known = s.q_world_body.coeffs().allFinite() && s.q_world_body.norm() > 1e-9;
  TrackingReference r;
  r.heading_rad = std::isfinite(heading_rad) ? heading_rad : 0.0;
  if (!attitude_known || !s.omega_body.allFinite() || !a_world_mps2.allFinite())
    return safe_command(s, r, ControlStatus::kInvalidInput);
  return from_acceleration(s, r, a_world_mps2);
}

So3Command So3Controller::level(const StateEstimate& s, double thrust_n) const {
  So3Command out = safe_command(s, TrackingReference{}, ControlStatus::kOk);
  out.thrust_n = std::clamp(std::isfinite(thrust_n) ? thrust_n : hover_thrust_n(), 0.0,
                            params_.throttle_limit * max_thrust_n_);
  out.a_thrust_world_mps2 = out.thrust_n / mass_kg_ * Vec3::UnitZ();
  return out;
}

}  // namespace dronument
