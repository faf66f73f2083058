// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/loop/reference_tracker.hpp"

#include <stdexcept>

namespace dronument {

TrackingReference reference_at(const Trajectory& desired, double t_s, double h_s) {
  TrackingReference r;
  Vec3 p, v, a_before, a_after;
  double yaw_before = 0.0, yaw_after = 0.0;
  desired.interpolate(t_s, r.p_world, r.v_world, r.a_world, r.heading_rad);
  desired.interpolate(t_s - h_s, p, v, a_before, yaw_before);
  desired.interpolate(t_s + h_s, p, v, a_after, yaw_after);
  r.j_world = (a_after - a_before) / (2.0 * h_s);
  r.heading_rate_rad_s = (yaw_after - yaw_before) / (2.0 * h_s);  // yaw samples are unwrapped
  return r;
}

DirectReference::DirectReference(const Trajectory& desired, double difference_s)
    : desired_(desired), h_(difference_s) {
  if (!(difference_s > 0.0))
    throw std::invalid_argument("DirectReference: difference_s must be positive");
}

TrackingReference DirectReference::track(double t_s, const StateEstimate& /*estimate*/) {
  return reference_at(desired_, t_s, h_);
}

}  // namespace dronument
