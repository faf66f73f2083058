// SPDX-License-Identifier: BSD-3-Clause
// Rigid-body multirotor: rotors with thrust and reaction torque, first-order motors with
// saturation, rotor and body drag, ground effect and floor contact, integrated with RK4.
#pragma once

#include <limits>

#include <Eigen/Geometry>

#include "dronument/dynamics/multirotor_params.hpp"

namespace dronument {

/// State of the vehicle: position and velocity of the centre of mass in the world frame,
/// attitude q_world_body (unit; rotates body vectors into the world), body rates and the
/// speed of every rotor.
struct MultirotorState {
  Vec3 p_world = Vec3::Zero();
  Vec3 v_world = Vec3::Zero();
  Eigen::Quaterniond q_world_body = Eigen::Quaterniond::Identity();
  Vec3 omega_body = Vec3::Zero();
  RotorVector rotor_speed_rad_s;
};

/// What acts on the vehicle at its current state, for an IMU, a battery and the logs.
struct MultirotorOutputs {
  Vec3 force_body_n = Vec3::Zero();  ///< rotors, drag and floor reaction, without gravity
  Vec3 torque_body_nm = Vec3::Zero();
  Vec3 a_world_mps2 = Vec3::Zero();              ///< acceleration of the centre of mass
  Vec3 specific_force_body_mps2 = Vec3::Zero();  ///< what an ideal accelerometer reads
  RotorVector rotor_thrust_n;
  double mechanical_power_w = 0.0;  ///< sum over rotors of reaction torque * rotor speed
  double electrical_power_w = 0.0;
};

/// A multirotor flying through (possibly moving) air above a floor.
class Multirotor {
 public:
  /// Starts at rest at the origin with the rotors at the minimum speed.
  explicit Multirotor(const MultirotorParams& params = {});

  const MultirotorParams& params() const { return params_; }
  const MultirotorState& state() const { return state_; }
  /// Throws if the rotor count differs from the params or a value is not finite.
  void set_state(const MultirotorState& state);
  double time_s() const { return time_s_; }

  /// Advances `dt_s` with one RK4 step. `rotor_speed_cmd_rad_s` (one per rotor) is saturated to
  /// the motors' range and held over the step; the air moves at `wind_world_mps`; the floor is
  /// the plane z = `floor_height_m` (-inf: none). Standing on the floor is a contact, not a
  /// collision: z is held at the rest height, the legs brake sliding by friction.
  void step(double dt_s, const RotorVector& rotor_speed_cmd_rad_s,
            const Vec3& wind_world_mps = Vec3::Zero(),
            double floor_height_m = -std::numeric_limits<double>::infinity());

  /// Forces, accelerations and power at the current state under the last step's command.
  MultirotorOutputs outputs() const;
  /// Whether the legs stand on the floor.
  bool on_floor() const { return on_floor_; }
  /// Vertical speed of the last touchdown if it happened in the last step, else 0.
  double touchdown_speed_mps() const { return touchdown_speed_mps_; }
  /// The velocity change the floor imposed in the last step that the forces of `outputs()` do
  /// not show (world frame): the descent speed stopped at touchdown, the friction's braking;
  /// an accelerometer feels it all the same.
  const Vec3& floor_dv_world_mps() const { return floor_dv_world_mps_; }
  /// The rotation the floor imposed in the last step (a rotation vector in the body frame
  /// before it): the legs set a tilted airframe level, which gyros feel all the same.
  const Vec3& floor_dtheta_body_rad() const { return floor_dtheta_body_rad_; }

  int rotor_count() const { return params_.rotor_count; }
  const RotorPositions& rotor_positions_body() const { return r_body_; }
  const RotorVector& rotor_spins() const { return spin_; }
  /// The command that carries the weight far from the floor in still air.
  RotorVector hover_command() const;
  /// A damaged propeller or a weak motor: rotor `rotor` gives `efficiency` (in [0, 1]) of its
  /// healthy thrust at the same speed (its drag torque scales with it). 1 heals it.
  void set_rotor_efficiency(int rotor, double efficiency);
  const RotorVector& rotor_efficiency() const { return efficiency_; }

 private:
  MultirotorParams params_;
  RotorPositions r_body_;
  RotorVector spin_;
  Vec3 inertia_inv_;
  MultirotorState state_;
  RotorVector command_;
  RotorVector efficiency_;
  Vec3 wind_world_ = Vec3::Zero();
  double floor_height_m_ = -std::numeric_limits<double>::infinity();
  double time_s_ = 0.0;
  bool on_floor_ = false;
  double touchdown_speed_mps_ = 0.0;
  Vec3 floor_dv_world_mps_ = Vec3::Zero();
  Vec3 floor_dtheta_body_rad_ = Vec3::Zero();
  bool near_floor_ = false;
  MultirotorState step_start_;
  Vec3 a_step_start_world_ = Vec3::Zero();

  void apply_floor(double dt_s);
};

}  // namespace dronument
