// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/sensors/sensor_suite.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <type_traits>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

// How many messages from `next` on are ready: those with `ready_at(k) <= t_now` (all that are
// left of the span when it is closed).
template <typename ReadyAt>
Eigen::Index ready_count(const StampClock& clock, Eigen::Index next, double t_now, bool closed,
                         ReadyAt ready_at) {
  Eigen::Index k = next;
  while (k < clock.count() && (closed || ready_at(k) <= t_now)) ++k;
  return k - next;
}

}  // namespace

SensorSuite::SensorSuite(const Scene& scene, const SensorSuiteParams& params, uint64_t seed,
                         double t0_s, double t1_s)
    : params_(params),
      t1_(t1_s),
      lidar_(scene, params.lidar, t0_s, t1_s, seed * 8 + 1),
      down_(scene, params.range_down, t0_s, t1_s, seed * 8 + 2),
      up_(scene, params.range_up, t0_s, t1_s, seed * 8 + 3),
      imu_clock_(t0_s, t1_s, params.imu.rate_hz, "imu") {
  require(params.imu_count >= 0, "imu_count must be >= 0");
  for (int i = 0; i < params.imu_count; ++i)
    imus_.emplace_back(params.imu, t0_s, t1_s, seed * 8 + 4 + uint64_t(i));
  if (params.depth.rate_hz > 0) depth_.emplace_back(scene, params.depth, t0_s, t1_s, seed * 8 + 7);
}

double SensorSuite::t_needed_s() const {
  double t = std::min({lidar_.clock().stamp(lidar_.next()), down_.clock().stamp(down_.next()),
                       up_.clock().stamp(up_.next()), imu_clock_.stamp(imu_next_)});
  if (!depth_.empty()) t = std::min(t, depth_[0].clock().stamp(depth_[0].next()));
  return t;
}

template <typename Source>
void SensorSuite::require_covers(const Source& source, double t_now_s) const {
  require(t_now_s <= source.t_end(), [&] {
    return "SensorSuite.poll: t_now_s = " + std::to_string(t_now_s) +
           " s is after the last state (" + std::to_string(source.t_end()) + " s)";
  });
  if constexpr (std::is_same_v<Source, StateHistory>) {
    require(!source.dropped() || t_needed_s() >= source.t_begin(), [&] {
      return "SensorSuite.poll: the history no longer holds t = " + std::to_string(t_needed_s()) +
             " s, which pending messages need; poll more often or keep a longer horizon_s";
    });
  }
}

template <typename Source>
SensorMessages SensorSuite::poll(const Source& source, double t_now_s) {
  require(std::isfinite(t_now_s), "SensorSuite.poll: t_now_s must be finite");
  require(t_now_s >= t_polled_, [&] {
    return "SensorSuite.poll: time goes backwards (" + std::to_string(t_now_s) + " s after " +
           std::to_string(t_polled_) + " s)";
  });
  require_covers(source, t_now_s);
  const bool closed = t_now_s >= t1_;
  SensorMessages out;

  const auto at_stamp = [](const StampClock& c) {
    return [&c](Eigen::Index k) { return c.stamp(k); };
  };
  const Eigen::Index scans = ready_count(lidar_.clock(), lidar_.next(), t_now_s, closed,
                                         [&](Eigen::Index k) { return lidar_.end_s(k); });
  out.lidar.angle_min_rad = lidar_.angle_min_rad();
  out.lidar.angle_increment_rad = lidar_.angle_increment_rad();
  out.lidar.time_increment_s = lidar_.time_increment_s();
  out.lidar.stamp_s.resize(scans);
  out.lidar.range_m.resize(scans, params_.lidar.beams);
  for (Eigen::Index k = 0; k < scans; ++k) {
    out.lidar.stamp_s[k] = lidar_.clock().stamp(lidar_.next());
    lidar_.measure(source, out.lidar.range_m.row(k).data());
  }

  for (auto [stream, readings] :
       {std::pair{&down_, &out.range_down}, std::pair{&up_, &out.range_up}}) {
    const Eigen::Index n =
        ready_count(stream->clock(), stream->next(), t_now_s, closed, at_stamp(stream->clock()));
    readings->stamp_s.resize(n);
    readings->range_m.resize(n);
    for (Eigen::Index k = 0; k < n; ++k) {
      readings->stamp_s[k] = stream->clock().stamp(stream->next());
      readings->range_m[k] = stream->measure(source);
    }
  }

  const Eigen::Index imu_n =
      imus_.empty() ? 0 : ready_count(imu_clock_, imu_next_, t_now_s, closed, at_stamp(imu_clock_));
  out.imu.resize(imus_.size());
  for (size_t i = 0; i < imus_.size(); ++i) {
    ImuReadings& r = out.imu[i];
    r.R_body_imu = imus_[i].R_body_imu();
    r.stamp_s.resize(imu_n);
    r.gyro_rps.resize(imu_n, 3);
    r.accel_mps2.resize(imu_n, 3);
    r.gyro_bias_rps.resize(imu_n, 3);
    r.accel_bias_mps2.resize(imu_n, 3);
  }
  for (Eigen::Index k = 0; k < imu_n; ++k, ++imu_next_) {
    const double t = imu_clock_.stamp(imu_next_);
    const double previous =
        imu_next_ > 0 ? imu_clock_.stamp(imu_next_ - 1) : t - 1.0 / params_.imu.rate_hz;
    const BodyState state = imu_state_at(source, previous, t);
    for (size_t i = 0; i < imus_.size(); ++i) {
      const ImuSample s = imus_[i].measure(state);
      ImuReadings& r = out.imu[i];
      r.stamp_s[k] = t;
      r.gyro_rps.row(k) = s.gyro_rps.transpose();
      r.accel_mps2.row(k) = s.accel_mps2.transpose();
      r.gyro_bias_rps.row(k) = s.gyro_bias_rps.transpose();
      r.accel_bias_mps2.row(k) = s.accel_bias_mps2.transpose();
    }
  }

  for (DepthCameraStream& camera : depth_) {
    const Eigen::Index n =
        ready_count(camera.clock(), camera.next(), t_now_s, closed, at_stamp(camera.clock()));
    out.depth.stamp_s.resize(n);
    out.depth.depth_m.resize(n, camera.pixels());
    for (Eigen::Index k = 0; k < n; ++k) {
      out.depth.stamp_s[k] = camera.clock().stamp(camera.next());
      camera.measure(source, out.depth.depth_m.row(k).data());
    }
  }
  t_polled_ = t_now_s;
  return out;
}

template SensorMessages SensorSuite::poll<Trajectory>(const Trajectory&, double);
template SensorMessages SensorSuite::poll<StateHistory>(const StateHistory&, double);

}  // namespace dronument
