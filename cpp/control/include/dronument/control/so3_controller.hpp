// SPDX-License-Identifier: BSD-3-Clause
// Geometric tracking control on SO(3) (Lee, Leok and McClamroch 2010), acceleration tracking:
// position and velocity errors plus the reference's acceleration give a desired force; its
// direction and the heading give a desired attitude; the attitude error and the jerk
// feed-forward give body rates for the autopilot's rate loop.
#pragma once

#include "dronument/control/control_types.hpp"
#include "dronument/dynamics/multirotor_params.hpp"

namespace dronument {

/// Gains are mass-normalized (the desired acceleration, m/s^2, per metre and per m/s); the
/// defaults are the ctu-mrs SE(3) controller's "soft" set.
struct So3ControllerParams {
  /// Position gains per world axis (1/s^2): horizontal 6, vertical 15.
  Vec3 kp_per_s2 = Vec3(6.0, 6.0, 15.0);
  /// Velocity gains per world axis (1/s): horizontal 4, vertical 8.
  Vec3 kv_per_s = Vec3(4.0, 4.0, 8.0);
  /// Attitude gain (1/s): body rate per radian of attitude error, on every axis.
  double kq_per_s = 5.0;
  /// Most tilt of the desired thrust direction from world z. 40 deg: inside the 35-45 deg of
  /// indoor flight, and at the throttle limit the default platform still carries its weight
  /// up to 52 deg (cos = hover share 0.55 / 0.9).
  double max_tilt_rad = 0.6981317007977318;
  /// Collective thrust is capped at this share of the rotors' maximum thrust.
  double throttle_limit = 0.9;
  /// Feed-forward of the reference's acceleration (into the force) and jerk (into body rates).
  bool acceleration_feedforward = true;
  bool jerk_feedforward = true;
  /// Feed-forward of the drag of the vehicle's model (body drag, and the rotors' H-force at
  /// hover speed) at the reference's velocity in still air: on a fast circle the drag is a
  /// rotating disturbance the feedback alone follows centimetres behind.
  bool drag_feedforward = true;
};

/// Throws std::invalid_argument naming the first field out of range.
void validate(const So3ControllerParams& params);

/// What the controller asks of the autopilot.
struct So3Command {
  double thrust_n = 0.0;                 ///< collective thrust along +z_body
  Vec3 omega_body_rad_s = Vec3::Zero();  ///< desired body rates
  Eigen::Quaterniond q_world_body_des = Eigen::Quaterniond::Identity();
  /// Desired specific thrust (m/s^2, world frame) after saturation: thrust_n ~ mass * its
  /// projection on the current z_body.
  Vec3 a_thrust_world_mps2 = Vec3::Zero();
  double tilt_des_rad = 0.0;  ///< tilt of the desired attitude from world z
  ControlStatus status = ControlStatus::kOk;
  bool tilt_limited = false;    ///< the horizontal acceleration was scaled to max_tilt_rad
  bool thrust_limited = false;  ///< the thrust was capped at throttle_limit
};

class So3Controller {
 public:
  /// `vehicle` gives the mass, gravity and the rotors' maximum thrust (the model the controller
  /// assumes, not the simulated truth).
  explicit So3Controller(const So3ControllerParams& params = {},
                         const MultirotorParams& vehicle = {});

  const So3ControllerParams& params() const { return params_; }
  double hover_thrust_n() const { return mass_kg_ * gravity_mps2_; }
  /// Level at the estimated heading with `thrust_n` (capped by the throttle limit): the
  /// attitude-only command of a landing without position feedback.
  So3Command level(const StateEstimate& estimate, double thrust_n) const;
  /// The command for a desired specific thrust `a_world_mps2` (gravity included, world frame)
  /// at `heading_rad`, within the tilt and throttle limits: what a landing without position
  /// feedback flies (the estimate's attitude and rates only are read).
  So3Command accelerate(const StateEstimate& estimate, const Vec3& a_world_mps2,
                        double heading_rad) const;
  double max_thrust_n() const { return max_thrust_n_; }

  /// One update. Never returns a non-finite command: see ControlStatus for the safe ones.
  So3Command update(const StateEstimate& estimate, const TrackingReference& reference) const;

 private:
  So3Command from_acceleration(const StateEstimate& s, const TrackingReference& r, Vec3 a) const;
  So3ControllerParams params_;
  double mass_kg_;
  double gravity_mps2_;
  double max_thrust_n_;
  Vec3 drag_linear_n_s_per_m_, drag_quadratic_n_s2_per_m2_;
  double rotor_drag_n_s_per_m_;  // all rotors' H-force at hover speed, in-plane

  So3Command safe_command(const StateEstimate& estimate, const TrackingReference& reference,
                          ControlStatus status) const;
};

}  // namespace dronument
