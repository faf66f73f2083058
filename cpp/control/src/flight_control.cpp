// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/control/flight_control.hpp"

#include <limits>
#include <stdexcept>
#include <string>

namespace dronument {

FlightControl::FlightControl(const So3ControllerParams& so3, const RateControllerParams& rate,
                             const MultirotorParams& vehicle, int control_every)
    : so3_(so3, vehicle), rate_(rate, vehicle), mixer_(vehicle), control_every_(control_every) {
  if (control_every < 1)
    throw std::invalid_argument("FlightControl: control_every must be at least 1, got " +
                                std::to_string(control_every));
}

void FlightControl::reset() {
  rate_.reset();
  steps_ = 0;
  saturated_ = false;
  command_ = So3Command();
  rotors_.resize(0);
}

FlightControlOutput FlightControl::step(const StateEstimate& estimate,
                                        const TrackingReference& reference, double dt_s) {
  if (steps_++ % control_every_ == 0) command_ = so3_.update(estimate, reference);
  return actuate(estimate, dt_s);
}

FlightControlOutput FlightControl::step_accelerate(const StateEstimate& estimate,
                                                   const Vec3& a_world_mps2, double heading_rad,
                                                   double dt_s) {
  if (steps_++ % control_every_ == 0)
    command_ = so3_.accelerate(estimate, a_world_mps2, heading_rad);
  return actuate(estimate, dt_s);
}

FlightControlOutput FlightControl::step_level(const StateEstimate& estimate, double thrust_n,
                                              double dt_s) {
  if (steps_++ % control_every_ == 0) command_ = so3_.level(estimate, thrust_n);
  return actuate(estimate, dt_s);
}

FlightControlOutput FlightControl::actuate(const StateEstimate& estimate, double dt_s) {
  const RateCommand torque =
      rate_.update(command_.omega_body_rad_s, estimate.omega_body, dt_s, saturated_);
  const MixerOutput rotors = mixer_.mix(command_.thrust_n, torque.torque_body_nm);
  saturated_ = rotors.saturated();
  rotors_ = rotors.rotor_speed_cmd_rad_s;
  FlightControlOutput out;
  out.rotor_speed_cmd_rad_s = rotors.rotor_speed_cmd_rad_s;
  out.status = command_.status;
  out.tilt_limited = command_.tilt_limited;
  out.thrust_limited = command_.thrust_limited;
  out.mixer_saturated = saturated_;
  return out;
}

Points fly_with_perfect_state(const MultirotorParams& vehicle, FlightControl& control,
                              const MultirotorState& start,
                              const std::vector<TrackingReference>& references, double dt_s,
                              const Vec3& wind_world_mps) {
  if (!(dt_s > 0.0)) throw std::invalid_argument("fly_with_perfect_state: dt_s must be positive");
  Multirotor body(vehicle);
  body.set_state(start);
  Points p(Eigen::Index(references.size()), 3);
  StateEstimate estimate;
  const double no_floor = -std::numeric_limits<double>::infinity();
  for (size_t k = 0; k < references.size(); ++k) {
    const MultirotorState& s = body.state();
    estimate.p_world = s.p_world;
    estimate.v_world = s.v_world;
    estimate.q_world_body = s.q_world_body;
    estimate.omega_body = s.omega_body;
    const FlightControlOutput out = control.step(estimate, references[k], dt_s);
    body.step(dt_s, out.rotor_speed_cmd_rad_s, wind_world_mps, no_floor);
    p.row(Eigen::Index(k)) = body.state().p_world.transpose();
  }
  return p;
}

}  // namespace dronument
