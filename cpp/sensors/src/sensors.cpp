// SPDX-License-Identifier: BSD-3-Clause
// The whole-span streams: each a loop over its sensor's stream (streams.hpp), so a flight
// simulated at once and one polled step by step give the same messages.
#include "dronument/sensors/sensors.hpp"

#include <vector>

#include "dronument/sensors/streams.hpp"

namespace dronument {

LidarScans simulate_lidar(const Trajectory& trajectory, const Scene& scene,
                          const LidarParams& params, double t0_s, double t1_s, uint64_t seed) {
  LidarStream stream(scene, params, t0_s, t1_s, seed);
  LidarScans out;
  const Eigen::Index n = stream.clock().count();
  out.stamp_s.resize(n);
  out.range_m.resize(n, params.beams);
  out.angle_min_rad = stream.angle_min_rad();
  out.angle_increment_rad = stream.angle_increment_rad();
  out.time_increment_s = stream.time_increment_s();
  for (Eigen::Index k = 0; k < n; ++k) {
    out.stamp_s[k] = stream.clock().stamp(k);
    stream.measure(trajectory, out.range_m.row(k).data());
  }
  return out;
}

RangeReadings simulate_rangefinder(const Trajectory& trajectory, const Scene& scene,
                                   const RangefinderParams& params, double t0_s, double t1_s,
                                   uint64_t seed) {
  RangefinderStream stream(scene, params, t0_s, t1_s, seed);
  RangeReadings out;
  const Eigen::Index n = stream.clock().count();
  out.stamp_s.resize(n);
  out.range_m.resize(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    out.stamp_s[k] = stream.clock().stamp(k);
    out.range_m[k] = stream.measure(trajectory);
  }
  return out;
}

ImuReadings simulate_imu(const Trajectory& trajectory, const ImuParams& params, double t0_s,
                         double t1_s, uint64_t seed) {
  return simulate_imus(trajectory, params, t0_s, t1_s, {seed}).front();
}

std::vector<ImuReadings> simulate_imus(const Trajectory& trajectory, const ImuParams& params,
                                       double t0_s, double t1_s,
                                       const std::vector<uint64_t>& seeds) {
  const StampClock clock(t0_s, t1_s, params.rate_hz, "imu");
  const Eigen::Index n = clock.count();
  std::vector<ImuStream> streams;
  std::vector<ImuReadings> out(seeds.size());
  for (size_t i = 0; i < seeds.size(); ++i) {
    streams.emplace_back(params, t0_s, t1_s, seeds[i]);
    ImuReadings& r = out[i];
    r.R_body_imu = streams.back().R_body_imu();
    r.stamp_s.resize(n);
    r.gyro_rps.resize(n, 3);
    r.accel_mps2.resize(n, 3);
    r.gyro_bias_rps.resize(n, 3);
    r.accel_bias_mps2.resize(n, 3);
  }
  for (Eigen::Index k = 0; k < n; ++k) {
    const double t = clock.stamp(k);
    const BodyState state =
        imu_state_at(trajectory, k > 0 ? clock.stamp(k - 1) : t - 1.0 / params.rate_hz, t);
    for (size_t i = 0; i < seeds.size(); ++i) {
      const ImuSample s = streams[i].measure(state);
      ImuReadings& r = out[i];
      r.stamp_s[k] = clock.stamp(k);
      r.gyro_rps.row(k) = s.gyro_rps.transpose();
      r.accel_mps2.row(k) = s.accel_mps2.transpose();
      r.gyro_bias_rps.row(k) = s.gyro_bias_rps.transpose();
      r.accel_bias_mps2.row(k) = s.accel_bias_mps2.transpose();
    }
  }
  return out;
}

DepthImages simulate_depth_camera(const Trajectory& trajectory, const Scene& scene,
                                  const DepthCameraParams& params, double t0_s, double t1_s,
                                  uint64_t seed) {
  DepthCameraStream stream(scene, params, t0_s, t1_s, seed);
  DepthImages out;
  const Eigen::Index n = stream.clock().count();
  out.stamp_s.resize(n);
  out.depth_m.resize(n, stream.pixels());
  for (Eigen::Index k = 0; k < n; ++k) {
    out.stamp_s[k] = stream.clock().stamp(k);
    stream.measure(trajectory, out.depth_m.row(k).data());
  }
  return out;
}

}  // namespace dronument
