// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/sensors/sensors.hpp"

#include <cmath>
#include <limits>
#include <vector>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

Mat3 rpy_matrix(const Vec3& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Vec3::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Vec3::UnitX()))
      .toRotationMatrix();
}

// Sample times t0, t0 + 1/rate, ... < t1.
VecX stamps(double t0, double t1, double rate_hz, const char* sensor) {
  require(rate_hz > 0 && std::isfinite(rate_hz),
          std::string(sensor) + ": rate_hz must be positive");
  require(std::isfinite(t0) && std::isfinite(t1) && t1 > t0,
          std::string(sensor) + ": need t1_s > t0_s");
  const Eigen::Index n = Eigen::Index(std::ceil((t1 - t0) * rate_hz - 1e-9));
  return VecX::LinSpaced(n, t0, t0 + double(n - 1) / rate_hz);
}

void require_range(double lo, double hi, const char* sensor) {
  require(lo >= 0 && hi > lo && std::isfinite(hi),
          std::string(sensor) + ": need 0 <= min_range_m < max_range_m");
}

}  // namespace

Mat3 Mount::R_body_sensor() const {
  return rpy_matrix(rpy_rad);
}

LidarScans simulate_lidar(const Trajectory& trajectory, const Scene& scene,
                          const LidarParams& params, double t0_s, double t1_s, uint64_t seed) {
  require(params.beams > 0, "lidar: beams must be positive");
  require_range(params.min_range_m, params.max_range_m, "lidar");
  require(params.noise_fraction >= 0 && params.dropout_probability >= 0 &&
              params.dropout_probability < 1,
          "lidar: noise_fraction must be >= 0 and dropout_probability in [0, 1)");
  LidarScans out;
  out.stamp_s = stamps(t0_s, t1_s, params.rate_hz, "lidar");
  out.angle_min_rad = -M_PI;
  out.angle_increment_rad = 2.0 * M_PI / params.beams;
  out.time_increment_s = 1.0 / (params.rate_hz * params.beams);
  out.range_m.resize(out.stamp_s.size(), params.beams);
  Rng rng(seed);
  const Mat3 R_bs = params.mount.R_body_sensor();
  const uint8_t pass = material_bit(Material::kGlass) | material_bit(Material::kThin);
  // Each beam is measured at its own time and pose: exact poses at knots every kKnot beams
  // (2.5 ms apart at the default rate); between knots the beam's origin and direction are
  // interpolated linearly (the direction renormalized), which differs from the exact attitude
  // by far less than a microradian.
  constexpr int kKnot = 40;
  const int knots = (params.beams + kKnot - 1) / kKnot + 1;
  std::vector<Vec3> d_body(static_cast<size_t>(params.beams));  // beam directions in the body frame
  for (int i = 0; i < params.beams; ++i) {
    const double angle = out.angle_min_rad + i * out.angle_increment_rad;
    d_body[size_t(i)] = R_bs * Vec3(std::cos(angle), std::sin(angle), 0.0);
  }
  std::vector<Vec3> knot_o(static_cast<size_t>(knots));
  std::vector<Mat3> knot_R(static_cast<size_t>(knots));
  std::vector<Vec3> o_world(d_body.size()), d_world(d_body.size());
  std::vector<double> range(d_body.size());
  for (Eigen::Index k = 0; k < out.stamp_s.size(); ++k) {
    for (int j = 0; j < knots; ++j) {
      const BodyState s = trajectory.pose_at(out.stamp_s[k] + j * kKnot * out.time_increment_s);
      knot_R[size_t(j)] = s.R_world_body;
      knot_o[size_t(j)] = s.p_world + s.R_world_body * params.mount.p_body_m;
    }
    // A scan in three passes (the same numbers as beam by beam, in tighter loops): the rays,
    // their ranges to the solids, then dust and noise in beam order.
    for (int i = 0; i < params.beams; ++i) {
      const size_t j = size_t(i / kKnot);
      const double w = double(i % kKnot) / kKnot;
      const Vec3& b = d_body[size_t(i)];
      d_world[size_t(i)] = ((1 - w) * (knot_R[j] * b) + w * (knot_R[j + 1] * b)).normalized();
      o_world[size_t(i)] = (1 - w) * knot_o[j] + w * knot_o[j + 1];
    }
    for (int i = 0; i < params.beams; ++i) {
      const double t = out.stamp_s[k] + i * out.time_increment_s;  // each beam at its own time
      range[size_t(i)] =
          scene.solid_range(o_world[size_t(i)], d_world[size_t(i)], params.max_range_m, t, pass);
    }
    for (int i = 0; i < params.beams; ++i) {
      double r = scene.with_dust(range[size_t(i)], params.max_range_m, rng);
      if (std::isfinite(r)) r += rng.normal() * params.noise_fraction * r;
      if (r < params.min_range_m || rng.chance(params.dropout_probability)) r = kNaN;
      out.range_m(k, i) = float(r);
    }
  }
  return out;
}

RangeReadings simulate_rangefinder(const Trajectory& trajectory, const Scene& scene,
                                   const RangefinderParams& params, double t0_s, double t1_s,
                                   uint64_t seed) {
  require_range(params.min_range_m, params.max_range_m, "rangefinder");
  require(params.noise_m >= 0, "rangefinder: noise_m must be >= 0");
  RangeReadings out;
  out.stamp_s = stamps(t0_s, t1_s, params.rate_hz, "rangefinder");
  out.range_m.resize(out.stamp_s.size());
  Rng rng(seed);
  const Vec3 axis = params.mount.R_body_sensor() * Vec3(0, 0, params.up ? 1.0 : -1.0);
  for (Eigen::Index k = 0; k < out.stamp_s.size(); ++k) {
    const BodyState s = trajectory.pose_at(out.stamp_s[k]);
    const Vec3 o = s.p_world + s.R_world_body * params.mount.p_body_m;
    double r = scene.cast(o, s.R_world_body * axis, params.max_range_m, s.t_s,
                          material_bit(Material::kGlass), rng);
    r = std::isfinite(r) ? r + rng.normal() * params.noise_m : kNaN;
    out.range_m[k] = r < params.min_range_m || r > params.max_range_m ? kNaN : r;
  }
  return out;
}

namespace {

void require_imu(const ImuParams& params) {
  require(params.gyro_noise_density >= 0 && params.accel_noise_density >= 0 &&
              params.gyro_bias_walk >= 0 && params.accel_bias_walk >= 0 &&
              params.gyro_bias_initial >= 0 && params.accel_bias_initial >= 0 &&
              params.misalignment_rad >= 0,
          "imu: noise, bias and misalignment parameters must be >= 0");
}

// One IMU's readings at `stamps`, where the body's true states are `states`.
ImuReadings imu_readings(const VecX& stamps, const std::vector<BodyState>& states,
                         const ImuParams& params, uint64_t seed) {
  ImuReadings out;
  out.stamp_s = stamps;
  const Eigen::Index n = out.stamp_s.size();
  out.gyro_rps.resize(n, 3);
  out.accel_mps2.resize(n, 3);
  out.gyro_bias_rps.resize(n, 3);
  out.accel_bias_mps2.resize(n, 3);
  Rng rng(seed);
  out.R_body_imu =
      rpy_matrix(Vec3(rng.normal(), rng.normal(), rng.normal()) * params.misalignment_rad);
  Vec3 bg(rng.normal(), rng.normal(), rng.normal()), ba(rng.normal(), rng.normal(), rng.normal());
  bg *= params.gyro_bias_initial;
  ba *= params.accel_bias_initial;
  const double dt = 1.0 / params.rate_hz;
  const double sg = params.gyro_noise_density * std::sqrt(params.rate_hz);
  const double sa = params.accel_noise_density * std::sqrt(params.rate_hz);
  const Mat3 R_ib = out.R_body_imu.transpose();
  for (Eigen::Index k = 0; k < n; ++k) {
    const BodyState& s = states[size_t(k)];
    const Vec3 specific_force =
        s.R_world_body.transpose() * (s.a_world + Vec3(0, 0, Trajectory::kGravity));
    const Vec3 wg(rng.normal(), rng.normal(), rng.normal()),
        wa(rng.normal(), rng.normal(), rng.normal());
    out.gyro_rps.row(k) = (R_ib * s.omega_body + bg + sg * wg).transpose();
    out.accel_mps2.row(k) = (R_ib * specific_force + ba + sa * wa).transpose();
    out.gyro_bias_rps.row(k) = bg.transpose();
    out.accel_bias_mps2.row(k) = ba.transpose();
    bg += params.gyro_bias_walk * std::sqrt(dt) * Vec3(rng.normal(), rng.normal(), rng.normal());
    ba += params.accel_bias_walk * std::sqrt(dt) * Vec3(rng.normal(), rng.normal(), rng.normal());
  }
  return out;
}

std::vector<BodyState> states_at(const Trajectory& trajectory, const VecX& stamps) {
  std::vector<BodyState> states(size_t(stamps.size()));
  for (Eigen::Index k = 0; k < stamps.size(); ++k) states[size_t(k)] = trajectory.at(stamps[k]);
  return states;
}

}  // namespace

ImuReadings simulate_imu(const Trajectory& trajectory, const ImuParams& params, double t0_s,
                         double t1_s, uint64_t seed) {
  require_imu(params);
  const VecX t = stamps(t0_s, t1_s, params.rate_hz, "imu");
  return imu_readings(t, states_at(trajectory, t), params, seed);
}

std::vector<ImuReadings> simulate_imus(const Trajectory& trajectory, const ImuParams& params,
                                       double t0_s, double t1_s,
                                       const std::vector<uint64_t>& seeds) {
  require_imu(params);
  const VecX t = stamps(t0_s, t1_s, params.rate_hz, "imu");
  const std::vector<BodyState> states = states_at(trajectory, t);
  std::vector<ImuReadings> out;
  out.reserve(seeds.size());
  for (const uint64_t seed : seeds) out.push_back(imu_readings(t, states, params, seed));
  return out;
}

DepthImages simulate_depth_camera(const Trajectory& trajectory, const Scene& scene,
                                  const DepthCameraParams& params, double t0_s, double t1_s,
                                  uint64_t seed) {
  require(params.width > 0 && params.height > 0, "depth camera: width and height must be positive");
  require(params.hfov_rad > 0 && params.hfov_rad < M_PI && params.vfov_rad > 0 &&
              params.vfov_rad < M_PI,
          "depth camera: fields of view must lie in (0, pi)");
  require_range(params.min_range_m, params.max_range_m, "depth camera");
  DepthImages out;
  out.stamp_s = stamps(t0_s, t1_s, params.rate_hz, "depth camera");
  out.depth_m.resize(out.stamp_s.size(), params.width * params.height);
  Rng rng(seed);
  const Mat3 R_bs = params.mount.R_body_sensor();
  const double fx = 0.5 * params.width / std::tan(0.5 * params.hfov_rad);
  const double fy = 0.5 * params.height / std::tan(0.5 * params.vfov_rad);
  // Pixel rays in the body frame and their length along the optical axis (sensor +x; image u
  // to the right, -y; v downwards, -z).
  const int pixels = params.width * params.height;
  std::vector<Vec3> d_body(static_cast<size_t>(pixels));
  std::vector<double> axial(static_cast<size_t>(pixels));
  for (int v = 0; v < params.height; ++v) {
    for (int u = 0; u < params.width; ++u) {
      const Vec3 ray(1.0, -(u + 0.5 - 0.5 * params.width) / fx,
                     -(v + 0.5 - 0.5 * params.height) / fy);
      d_body[size_t(v * params.width + u)] = R_bs * ray.normalized();
      axial[size_t(v * params.width + u)] = 1.0 / ray.norm();
    }
  }
  std::vector<Vec3> d_world(static_cast<size_t>(pixels));
  std::vector<double> range(static_cast<size_t>(pixels));
  for (Eigen::Index k = 0; k < out.stamp_s.size(); ++k) {
    const BodyState s = trajectory.pose_at(out.stamp_s[k]);
    const Vec3 o = s.p_world + s.R_world_body * params.mount.p_body_m;
    // Rays, ranges to the solids, then dust and noise in pixel order (as the lidar does).
    for (int i = 0; i < pixels; ++i) d_world[size_t(i)] = s.R_world_body * d_body[size_t(i)];
    for (int i = 0; i < pixels; ++i) {
      range[size_t(i)] = scene.solid_range(o, d_world[size_t(i)], params.max_range_m, s.t_s,
                                           material_bit(Material::kGlass));
    }
    for (int i = 0; i < pixels; ++i) {
      const double r = scene.with_dust(range[size_t(i)], params.max_range_m, rng);
      double depth = std::isfinite(r) ? r * axial[size_t(i)] : kNaN;  // along the optical axis
      if (std::isfinite(depth)) depth += rng.normal() * params.noise_fraction * depth;
      out.depth_m(k, i) = float(depth < params.min_range_m ? kNaN : depth);
    }
  }
  return out;
}

}  // namespace dronument
