// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/sensors/state_history.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

template <typename Derived>
bool finite(const Eigen::MatrixBase<Derived>& m) {
  return m.allFinite();
}

}  // namespace

StateHistory::StateHistory(double horizon_s) : horizon_s_(horizon_s) {
  require_positive(horizon_s, "StateHistory horizon_s");
}

void StateHistory::append(double t_s, const Vec3& p_world, const Vec3& v_world, const Vec3& a_world,
                          const Eigen::Quaterniond& q_world_body, const Vec3& omega_body,
                          const Vec3& specific_force_body, const Vec3& impulse_dv_world,
                          const Vec3& impulse_dtheta_body) {
  require(std::isfinite(t_s), "StateHistory: t_s must be finite");
  require(finite(p_world) && finite(v_world) && finite(a_world) && finite(omega_body) &&
              finite(specific_force_body) && finite(q_world_body.coeffs()) &&
              finite(impulse_dv_world) && finite(impulse_dtheta_body),
          [&] {
            return "StateHistory: non-finite state (NaN or inf) at t_s = " + std::to_string(t_s);
          });
  require(q_world_body.norm() > 1e-9, "StateHistory: q_world_body must be a non-zero quaternion");
  require(samples_.empty() || t_s > samples_.back().t_s, [&] {
    return "StateHistory: time goes backwards or repeats (" + std::to_string(t_s) + " s after " +
           std::to_string(samples_.back().t_s) + " s)";
  });
  samples_.push_back(Sample{t_s, p_world, v_world, a_world, q_world_body.normalized(), omega_body,
                            specific_force_body, impulse_dv_world, impulse_dtheta_body});
  // Keep the newest sample at or before t_s - horizon_s, so the whole horizon interpolates.
  while (samples_.size() > 2 && samples_[1].t_s <= t_s - horizon_s_) {
    samples_.pop_front();
    dropped_ = true;
  }
}

void StateHistory::append(const BodyState& s) {
  append(s.t_s, s.p_world, s.v_world, s.a_world, Eigen::Quaterniond(s.R_world_body), s.omega_body,
         s.specific_force_body);
}

Vec3 StateHistory::impulse_dv_world(double t0_s, double t1_s) const {
  Vec3 dv = Vec3::Zero();
  for (auto it = samples_.rbegin(); it != samples_.rend() && it->t_s > t0_s; ++it)
    if (it->t_s <= t1_s) dv += it->impulse_dv_world;
  return dv;
}

Vec3 StateHistory::impulse_dtheta_body(double t0_s, double t1_s) const {
  Vec3 dtheta = Vec3::Zero();
  for (auto it = samples_.rbegin(); it != samples_.rend() && it->t_s > t0_s; ++it)
    if (it->t_s <= t1_s) dtheta += it->impulse_dtheta_body;
  return dtheta;
}

double StateHistory::t_begin() const {
  require(!samples_.empty(), "StateHistory is empty: append a state first");
  return samples_.front().t_s;
}

double StateHistory::t_end() const {
  require(!samples_.empty(), "StateHistory is empty: append a state first");
  return samples_.back().t_s;
}

void StateHistory::locate(double t_s, size_t& i, double& w) const {
  require(!samples_.empty(), "StateHistory is empty: append a state first");
  require(std::isfinite(t_s), "StateHistory: query time must be finite");
  if (samples_.size() == 1 || t_s <= samples_.front().t_s) {
    i = 0;
    w = 0.0;
    return;
  }
  if (t_s >= samples_.back().t_s) {
    i = samples_.size() - 2;
    w = 1.0;
    return;
  }
  const auto it = std::upper_bound(samples_.begin(), samples_.end(), t_s,
                                   [](double t, const Sample& s) { return t < s.t_s; });
  i = size_t(it - samples_.begin()) - 1;
  w = (t_s - samples_[i].t_s) / (samples_[i + 1].t_s - samples_[i].t_s);
}

BodyState StateHistory::pose_at(double t_s) const {
  size_t i;
  double w;
  locate(t_s, i, w);
  BodyState s;
  s.t_s = t_s;
  const Sample& a = samples_[i];
  if (w == 0.0) {
    s.p_world = a.p_world;
    s.v_world = a.v_world;
    s.a_world = a.a_world;
    s.R_world_body = a.q_world_body.toRotationMatrix();
    return s;
  }
  const Sample& b = samples_[i + 1];
  s.p_world = (1 - w) * a.p_world + w * b.p_world;
  s.v_world = (1 - w) * a.v_world + w * b.v_world;
  s.a_world = (1 - w) * a.a_world + w * b.a_world;
  s.R_world_body = a.q_world_body.slerp(w, b.q_world_body).toRotationMatrix();
  return s;
}

BodyState StateHistory::at(double t_s) const {
  BodyState s = pose_at(t_s);
  size_t i;
  double w;
  locate(t_s, i, w);
  const Sample& a = samples_[i];
  if (w == 0.0) {
    s.omega_body = a.omega_body;
    s.specific_force_body = a.specific_force_body;
    return s;
  }
  const Sample& b = samples_[i + 1];
  s.omega_body = (1 - w) * a.omega_body + w * b.omega_body;
  s.specific_force_body = (1 - w) * a.specific_force_body + w * b.specific_force_body;
  return s;
}

}  // namespace dronument
