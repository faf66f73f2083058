// SPDX-License-Identifier: BSD-3-Clause
// Air moving through a building: the stack effect through its openings plus seeded gusts.
#pragma once

#include <cstdint>
#include <vector>

#include "dronument/core/random.hpp"
#include "dronument/core/types.hpp"

namespace dronument {

/// An opening of the building (a door, a window) that air flows through.
struct WindOpening {
  Vec3 p_world = Vec3::Zero();        ///< centre of the opening
  Vec3 normal_world = Vec3::UnitX();  ///< unit, pointing into the building
  double radius_m = 1.0;              ///< radius of a round opening of the same area
  double flow_m3_s = 0.0;             ///< > 0: air enters (a low door), < 0: leaves (a high window)
};

struct WindFieldParams {
  std::vector<WindOpening> openings;
  /// Uniform wind added everywhere (metres per second, world frame).
  Vec3 mean_world_mps = Vec3::Zero();
  /// Gusts: per world axis a first-order Gauss-Markov (Ornstein-Uhlenbeck) process with this
  /// stationary standard deviation and correlation time, the same everywhere in the building.
  Vec3 gust_sigma_mps = Vec3::Zero();
  double gust_time_constant_s = 2.0;
  uint64_t seed = 0;
};

/// The stack effect of the default church (ChurchParams defaults): warm air leaves through the
/// twelve clerestory windows, `flow_m3_s` in total, and as much enters through the west door and
/// the south side door (split by their areas).
WindFieldParams church_stack_effect(double flow_m3_s = 8.0, double gust_sigma_mps = 0.0,
                                    uint64_t seed = 0);

/// Steady flow plus gusts. Each opening is a point source (or sink) of its flow placed one
/// radius behind the opening (outside the building), so the air at the opening's centre moves at
/// flow / (2 pi radius^2) along its normal and the speed falls with the squared distance
/// (a half-space source; potential flow, no walls modelled).
class WindField {
 public:
  explicit WindField(const WindFieldParams& params = {});

  const WindFieldParams& params() const { return params_; }
  /// Steady part at a point (metres per second, world frame).
  Vec3 steady_at(const Vec3& p_world) const;
  Points steady_at(const PointsRef& p_world) const;
  /// Current gust (uniform in space).
  const Vec3& gust_world_mps() const { return gust_; }
  /// Steady part plus the current gust.
  Vec3 at(const Vec3& p_world) const { return steady_at(p_world) + gust_; }
  /// Advances the gusts by `dt_s` (exact discretization of the Ornstein-Uhlenbeck process).
  void advance(double dt_s);
  /// The next `count` gusts at steps of `dt_s`, one row each.
  Points gusts(int count, double dt_s);
  /// Back to the start of the gust sequence of `seed`.
  void reset(uint64_t seed);

 private:
  WindFieldParams params_;
  Rng rng_;
  Vec3 gust_ = Vec3::Zero();
  double cached_dt_s_ = -1.0, decay_ = 0.0, kick_ = 0.0;
};

}  // namespace dronument
