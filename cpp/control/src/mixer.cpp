// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/control/mixer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <Eigen/LU>

#include "dronument/core/check.hpp"

namespace dronument {

namespace {

constexpr double kTolerance = 1e-9;

// The largest k in [0, 1] for which some collective s puts every rotor thrust
// s d_i + k u_i inside [lo, hi]: for every pair (i, j), (lo - k u_i) / d_i <= (hi - k u_j) / d_j.
double largest_fitting_scale(const RotorVector& d, const RotorVector& u, double lo, double hi) {
  double k = 1.0;
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    for (Eigen::Index j = 0; j < d.size(); ++j) {
      const double slope = u[j] / d[j] - u[i] / d[i];
      if (slope > 0.0) k = std::min(k, (hi / d[j] - lo / d[i]) / slope);
    }
  }
  return std::max(0.0, k);
}

// The collective range that keeps s d_i + base_i inside [lo, hi] for every rotor.
std::pair<double, double> collective_range(const RotorVector& d, const RotorVector& base, double lo,
                                           double hi) {
  double s_lo = -std::numeric_limits<double>::infinity();
  double s_hi = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    s_lo = std::max(s_lo, (lo - base[i]) / d[i]);
    s_hi = std::min(s_hi, (hi - base[i]) / d[i]);
  }
  return {s_lo, std::max(s_lo, s_hi)};
}

// The largest c in [0, 1] keeping base_i + c u_i inside [lo, hi].
double largest_addable_scale(const RotorVector& base, const RotorVector& u, double lo, double hi) {
  double c = 1.0;
  for (Eigen::Index i = 0; i < u.size(); ++i) {
    if (u[i] > 0.0) c = std::min(c, (hi - base[i]) / u[i]);
    if (u[i] < 0.0) c = std::min(c, (lo - base[i]) / u[i]);
  }
  return std::max(0.0, c);
}

}  // namespace

Mixer::Mixer(const MultirotorParams& vehicle) {
  validate(vehicle);
  const RotorPositions r = rotor_positions_body(vehicle);
  const RotorVector spin = rotor_spins(vehicle);
  const int n = vehicle.rotor_count;
  allocation_.resize(4, n);
  for (int i = 0; i < n; ++i) {
    // r x (0, 0, T) = (r_y T, -r_x T, 0); the reaction torque opposes the spin.
    allocation_.col(i) << 1.0, r(i, 1), -r(i, 0), -spin[i] * vehicle.torque_coefficient_m;
  }
  const Eigen::Matrix4d gram = allocation_ * allocation_.transpose();
  require(std::abs(gram.determinant()) > 1e-12,
          "the rotor layout cannot produce every thrust and torque (singular allocation)");
  inverse_ = allocation_.transpose() * gram.inverse();
  require((inverse_.col(0).array() > 0.0).all(),
          "the rotor layout needs every rotor to share the collective thrust");
  kf_ = vehicle.thrust_coefficient_n_per_rad2_s2;
  thrust_min_ = kf_ * vehicle.min_rotor_speed_rad_s * vehicle.min_rotor_speed_rad_s;
  thrust_max_ = kf_ * vehicle.max_rotor_speed_rad_s * vehicle.max_rotor_speed_rad_s;
}

MixerOutput Mixer::mix(double thrust_n, const Vec3& torque_body_nm) const {
  Wrench w;
  w << thrust_n, torque_body_nm;
  return mix(w);
}

MixerOutput Mixer::mix(const Wrench& w) const {
  require(w.allFinite(), "the thrust and torques to mix must be finite");
  const RotorVector d = inverse_.col(0);
  const RotorVector roll_pitch = inverse_.col(1) * w[1] + inverse_.col(2) * w[2];
  const RotorVector yaw = inverse_.col(3) * w[3];
  MixerOutput out;
  // 1. Roll and pitch: scaled down only if no collective at all makes them fit.
  const double k = largest_fitting_scale(d, roll_pitch, thrust_min_, thrust_max_);
  out.roll_pitch_limited = k < 1.0 - kTolerance;
  const RotorVector attitude = k * roll_pitch;
  // 2. Collective thrust: the nearest that fits beside them.
  const auto [s_lo, s_hi] = collective_range(d, attitude, thrust_min_, thrust_max_);
  const double s = std::clamp(w[0], s_lo, s_hi);
  out.thrust_limited = std::abs(s - w[0]) > kTolerance * std::max(1.0, std::abs(w[0]));
  const RotorVector base = s * d + attitude;
  // 3. Yaw: what room is left.
  const double c = largest_addable_scale(base, yaw, thrust_min_, thrust_max_);
  out.yaw_limited = c < 1.0 - kTolerance;
  out.rotor_thrust_n = (base + c * yaw).cwiseMax(thrust_min_).cwiseMin(thrust_max_);
  out.rotor_speed_cmd_rad_s = (out.rotor_thrust_n / kf_).cwiseSqrt();
  out.achieved = allocation_ * out.rotor_thrust_n;
  return out;
}

}  // namespace dronument
