// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/dynamics/wind_field.hpp"

#include <cmath>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {

namespace {

void validate(const WindFieldParams& p) {
  for (size_t i = 0; i < p.openings.size(); ++i) {
    const WindOpening& o = p.openings[i];
    const std::string name = "openings[" + std::to_string(i) + "]";
    require(o.p_world.allFinite() && o.normal_world.allFinite() && std::isfinite(o.flow_m3_s),
            name + " has a non-finite value");
    require(std::abs(o.normal_world.norm() - 1.0) < 1e-6, name + ".normal_world must be unit");
    require_positive(o.radius_m, name + ".radius_m");
  }
  require(p.mean_world_mps.allFinite(), "mean_world_mps must be finite");
  require(p.gust_sigma_mps.allFinite() && (p.gust_sigma_mps.array() >= 0.0).all(),
          "gust_sigma_mps must be finite and non-negative");
  require_positive(p.gust_time_constant_s, "gust_time_constant_s");
}

}  // namespace

WindFieldParams church_stack_effect(double flow_m3_s, double gust_sigma_mps, uint64_t seed) {
  require(std::isfinite(flow_m3_s) && flow_m3_s >= 0.0, "flow_m3_s must be finite, >= 0");
  require(std::isfinite(gust_sigma_mps) && gust_sigma_mps >= 0.0,
          "gust_sigma_mps must be finite, >= 0");
  // Default church: west door 2.6 m x 4.2 m at x = 0, south door 1.6 m x 3 m at y = -9 in the
  // second bay, clerestory windows 1.2 m x 1.7 m at y = +-5.3 over the six bays of 5 m.
  const double west_area = 2.6 * 4.2, south_area = 1.6 * 3.0, window_area = 1.2 * 1.7;
  const double doors = west_area + south_area;
  WindFieldParams p;
  p.openings.push_back({Vec3(0.0, 0.0, 2.1), Vec3::UnitX(), std::sqrt(west_area / M_PI),
                        flow_m3_s * west_area / doors});
  p.openings.push_back({Vec3(7.5, -9.0, 1.5), Vec3::UnitY(), std::sqrt(south_area / M_PI),
                        flow_m3_s * south_area / doors});
  for (int bay = 0; bay < 6; ++bay) {
    for (const double side : {-1.0, 1.0}) {
      p.openings.push_back({Vec3(2.5 + 5.0 * bay, side * 5.3, 8.65), Vec3(0.0, -side, 0.0),
                            std::sqrt(window_area / M_PI), -flow_m3_s / 12.0});
    }
  }
  p.gust_sigma_mps = Vec3(1.0, 1.0, 0.5) * gust_sigma_mps;
  p.seed = seed;
  return p;
}

WindField::WindField(const WindFieldParams& params) : params_(params), rng_(params.seed) {
  validate(params_);
}

Vec3 WindField::steady_at(const Vec3& p_world) const {
  Vec3 v = params_.mean_world_mps;
  for (const WindOpening& o : params_.openings) {
    const Vec3 d = p_world - (o.p_world - o.radius_m * o.normal_world);
    // Closer than a radius to the source point is outside the building: held at that radius.
    const double r = std::max(d.norm(), o.radius_m);
    v += o.flow_m3_s / (2.0 * M_PI * r * r * r) * d;
  }
  return v;
}

Points WindField::steady_at(const PointsRef& p_world) const {
  require_finite(p_world, "p_world");
  Points out(p_world.rows(), 3);
  for (Eigen::Index i = 0; i < p_world.rows(); ++i)
    out.row(i) = steady_at(Vec3(p_world.row(i).transpose())).transpose();
  return out;
}

void WindField::advance(double dt_s) {
  require(dt_s > 0.0 && std::isfinite(dt_s), "dt_s must be a positive finite number of seconds");
  if (dt_s != cached_dt_s_) {
    cached_dt_s_ = dt_s;
    decay_ = std::exp(-dt_s / params_.gust_time_constant_s);
    kick_ = std::sqrt(1.0 - decay_ * decay_);
  }
  for (int a = 0; a < 3; ++a)
    gust_[a] = decay_ * gust_[a] + kick_ * params_.gust_sigma_mps[a] * rng_.normal();
}

Points WindField::gusts(int count, double dt_s) {
  require(count >= 0, "count must be non-negative");
  Points out(count, 3);
  for (int i = 0; i < count; ++i) {
    advance(dt_s);
    out.row(i) = gust_.transpose();
  }
  return out;
}

void WindField::reset(uint64_t seed) {
  params_.seed = seed;
  rng_ = Rng(seed);
  gust_.setZero();
}

}  // namespace dronument
