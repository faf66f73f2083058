// SPDX-License-Identifier: BSD-3-Clause
// Each sensor model as a stream: one message after another from any source of true states (a
// Trajectory, a StateHistory), each stream with its own random numbers. The batch functions of
// sensors.hpp and the SensorSuite both loop over these.
#pragma once

#include <limits>
#include <vector>

#include "dronument/sensors/sensors.hpp"

namespace dronument {

/// A stream's stamps from `t0_s` at `rate_hz`. Over a closed span [t0, t1) they are spread
/// evenly as the batch functions have always placed them (the last at t0 + (n - 1) / rate, the
/// same bits); over an open span (t1 = +inf) they are t0 + k / rate.
class StampClock {
 public:
  StampClock(double t0_s, double t1_s, double rate_hz, const char* sensor);
  /// Number of stamps in a closed span (the largest Index when open).
  Eigen::Index count() const { return count_; }
  double stamp(Eigen::Index k) const;

 private:
  double t0_, rate_, last_ = 0, step_ = 0;
  Eigen::Index count_;
  bool open_, flip_ = false;
};

/// The 2-D lidar, one revolution (scan) per message; beam i at stamp + i * time_increment.
class LidarStream {
 public:
  LidarStream(const Scene& scene, const LidarParams& params, double t0_s, double t1_s,
              uint64_t seed);
  const StampClock& clock() const { return clock_; }
  double angle_min_rad() const { return -M_PI; }
  double angle_increment_rad() const { return 2.0 * M_PI / params_.beams; }
  double time_increment_s() const { return 1.0 / (params_.rate_hz * params_.beams); }
  /// When scan `k` is complete: its last pose knot, one revolution after its stamp.
  double end_s(Eigen::Index k) const;
  /// Index of the next scan.
  Eigen::Index next() const { return next_; }
  /// Measures the next scan into `range_m` (`beams` values).
  template <typename Source>
  void measure(const Source& source, float* range_m);

 private:
  const Scene& scene_;
  LidarParams params_;
  StampClock clock_;
  Rng rng_;
  Eigen::Index next_ = 0;
  Mat3 R_body_sensor_;
  std::vector<Vec3> d_body_, knot_o_, o_world_, d_world_;
  std::vector<Mat3> knot_R_;
  std::vector<double> range_;
};

/// A single-beam rangefinder, one reading per stamp (NaN where invalid).
class RangefinderStream {
 public:
  RangefinderStream(const Scene& scene, const RangefinderParams& params, double t0_s, double t1_s,
                    uint64_t seed);
  const StampClock& clock() const { return clock_; }
  Eigen::Index next() const { return next_; }
  /// The next reading.
  template <typename Source>
  double measure(const Source& source);

 private:
  const Scene& scene_;
  RangefinderParams params_;
  StampClock clock_;
  Rng rng_;
  Eigen::Index next_ = 0;
  Vec3 axis_body_;
};

/// One IMU reading: gyro and specific force in the IMU frame, and the true biases.
struct ImuSample {
  Vec3 gyro_rps, accel_mps2, gyro_bias_rps, accel_bias_mps2;
};

/// The body's state at `t_s` as an IMU reads it: the instantaneous specific force plus the
/// velocity changes of impulses (touchdown, floor friction) since the previous reading at
/// `previous_s`, spread over that period, as an integrating (delta-velocity) accelerometer
/// feels them; a source without impulses (a prescribed trajectory, flight in the air) reads as
/// at(). Consecutive readings pass the same stamp as one's end and the next one's start, so an
/// impulse counts once; so do the attitude impulses (the legs levelling the airframe) for the
/// gyros. `Source`: anything with `at(t)`, `impulse_dv_world(t0, t1)` and
/// `impulse_dtheta_body(t0, t1)` (Trajectory, StateHistory).
template <typename Source>
BodyState imu_state_at(const Source& source, double previous_s, double t_s) {
  BodyState s = source.at(t_s);
  const Vec3 dv = source.impulse_dv_world(previous_s, t_s);
  if (!dv.isZero(0.0) && t_s > previous_s)
    s.specific_force_body += s.R_world_body.transpose() * (dv / (t_s - previous_s));
  const Vec3 dtheta = source.impulse_dtheta_body(previous_s, t_s);
  if (!dtheta.isZero(0.0) && t_s > previous_s) s.omega_body += dtheta / (t_s - previous_s);
  return s;
}

/// One IMU: its misalignment and turn-on biases are drawn at construction, then noise and bias
/// walk reading by reading. Several IMUs share the body's state at a stamp.
class ImuStream {
 public:
  ImuStream(const ImuParams& params, double t0_s, double t1_s, uint64_t seed);
  const StampClock& clock() const { return clock_; }
  const Mat3& R_body_imu() const { return R_body_imu_; }
  Eigen::Index next() const { return next_; }
  /// The next reading, where the body's true state (from `imu_state_at`, with angular velocity
  /// and the period's mean specific force) is `state`.
  ImuSample measure(const BodyState& state);

 private:
  ImuParams params_;
  StampClock clock_;
  Rng rng_;
  Eigen::Index next_ = 0;
  Mat3 R_body_imu_, R_imu_body_;
  Vec3 bg_, ba_;
};

/// The front depth camera, one image (width * height depths, row-major) per stamp.
/// The depth camera's pixel rays in the body frame (unit, row-major from the top-left) and, in
/// `axial`, each ray's length along the optical axis per unit range.
std::vector<Vec3> depth_pixel_rays_body(const DepthCameraParams& params,
                                        std::vector<double>* axial = nullptr);

class DepthCameraStream {
 public:
  DepthCameraStream(const Scene& scene, const DepthCameraParams& params, double t0_s, double t1_s,
                    uint64_t seed);
  const StampClock& clock() const { return clock_; }
  int pixels() const { return params_.width * params_.height; }
  Eigen::Index next() const { return next_; }
  /// Measures the next image into `depth_m` (`pixels()` values).
  template <typename Source>
  void measure(const Source& source, float* depth_m);

 private:
  const Scene& scene_;
  DepthCameraParams params_;
  StampClock clock_;
  Rng rng_;
  Eigen::Index next_ = 0;
  std::vector<Vec3> d_body_, d_world_;
  std::vector<double> axial_, range_;
};

}  // namespace dronument
