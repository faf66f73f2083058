// SPDX-License-Identifier: BSD-3-Clause
// Simulated onboard sensors (paper hardware as defaults): a 2-D lidar (RPLIDAR A3 class), up
// and down rangefinders (LIDAR-Lite v3 class), IMUs, and a front depth camera. Every model
// ray-casts into a Scene (the world), never into a prepared map.
#pragma once

#include <cstdint>
#include <vector>

#include "dronument/sensors/scene.hpp"
#include "dronument/sensors/trajectory.hpp"

namespace dronument {

using FloatRows = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// A rigid mount on the body: translation and roll, pitch, yaw (radians, applied z-y-x).
struct Mount {
  Vec3 p_body_m = Vec3::Zero();
  Vec3 rpy_rad = Vec3::Zero();
  Mat3 R_body_sensor() const;
};

struct LidarParams {
  double rate_hz = 20.0;
  int beams = 800;  ///< per revolution (16,000 samples/s at 20 Hz)
  double min_range_m = 0.15;
  double max_range_m = 25.0;
  double noise_fraction = 0.01;        ///< 1-sigma range noise as a fraction of the range
  double dropout_probability = 0.002;  ///< beams without a reading (NaN)
  Mount mount{Vec3(0.0, 0.0, 0.12), Vec3::Zero()};
};
/// Scans: one row per revolution, stamped at its start; beam i is measured at stamp + i *
/// time_increment at angle angle_min + i * angle_increment in the sensor frame (the sensor's
/// x-y plane, tilting with the vehicle). +inf: no return within range; NaN: dropout.
struct LidarScans {
  VecX stamp_s;
  FloatRows range_m;
  double angle_min_rad = 0, angle_increment_rad = 0, time_increment_s = 0;
};
LidarScans simulate_lidar(const Trajectory& trajectory, const Scene& scene,
                          const LidarParams& params, double t0_s, double t1_s, uint64_t seed);

struct RangefinderParams {
  double rate_hz = 100.0;
  double min_range_m = 0.05;
  double max_range_m = 40.0;
  double noise_m = 0.025;
  bool up = false;  ///< looks along +z of the body (else -z)
  Mount mount{Vec3(0.0, 0.0, -0.08), Vec3::Zero()};
};
/// Readings; NaN where invalid (nothing within range, or closer than the minimum).
struct RangeReadings {
  VecX stamp_s;
  VecX range_m;
};
RangeReadings simulate_rangefinder(const Trajectory& trajectory, const Scene& scene,
                                   const RangefinderParams& params, double t0_s, double t1_s,
                                   uint64_t seed);

struct ImuParams {
  double rate_hz = 100.0;
  double gyro_noise_density = 2.4e-4;   ///< rad/s/sqrt(Hz)
  double accel_noise_density = 2.0e-3;  ///< m/s^2/sqrt(Hz)
  double gyro_bias_walk = 2.0e-5;       ///< rad/s^2/sqrt(Hz)
  double accel_bias_walk = 3.0e-4;      ///< m/s^3/sqrt(Hz)
  double gyro_bias_initial = 2.0e-3;    ///< 1-sigma of the turn-on bias, rad/s
  double accel_bias_initial = 5.0e-2;   ///< m/s^2
  double misalignment_rad = 0.005;      ///< 1-sigma of the fixed mounting error per axis
};
/// Gyro (rad/s) and specific force (m/s^2) in the IMU frame, and the true biases.
struct ImuReadings {
  VecX stamp_s;
  Points gyro_rps, accel_mps2, gyro_bias_rps, accel_bias_mps2;
  Mat3 R_body_imu = Mat3::Identity();
};
ImuReadings simulate_imu(const Trajectory& trajectory, const ImuParams& params, double t0_s,
                         double t1_s, uint64_t seed);
/// Several IMUs of the same kind on one body, one seed each (the body's states are computed once):
/// the same readings as `simulate_imu` with each seed.
std::vector<ImuReadings> simulate_imus(const Trajectory& trajectory, const ImuParams& params,
                                       double t0_s, double t1_s,
                                       const std::vector<uint64_t>& seeds);

struct DepthCameraParams {
  double rate_hz = 3.0;  ///< 0: no depth camera
  int width = 64, height = 48;
  double hfov_rad = 87.0 * M_PI / 180.0, vfov_rad = 58.0 * M_PI / 180.0;
  double min_range_m = 0.2, max_range_m = 10.0;
  double noise_fraction = 0.005;
  Mount mount{Vec3(0.15, 0.0, 0.0), Vec3::Zero()};
  ///< looks along body +x
};

/// Every sensor of the vehicle: the lidar, the down and up rangefinders, `imu_count` IMUs of
/// one model (each its own seed and misalignment) and the front depth camera.
struct SensorSuiteParams {
  LidarParams lidar;
  RangefinderParams range_down;
  RangefinderParams range_up{100.0, 0.05, 40.0,
                             0.025, true, Mount{Vec3(0.0, 0.0, 0.10), Vec3::Zero()}};
  int imu_count = 3;
  ImuParams imu;
  DepthCameraParams depth;
};

/// Depth images (one row of width * height values, row-major from the top-left) of the depth
/// along the optical axis; NaN without a return. Thin objects are seen; glass is not.
struct DepthImages {
  VecX stamp_s;
  FloatRows depth_m;
};
DepthImages simulate_depth_camera(const Trajectory& trajectory, const Scene& scene,
                                  const DepthCameraParams& params, double t0_s, double t1_s,
                                  uint64_t seed);

}  // namespace dronument
