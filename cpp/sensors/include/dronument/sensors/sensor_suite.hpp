// SPDX-License-Identifier: BSD-3-Clause
// Every sensor of the vehicle generated as the flight goes: poll it with the true states so far
// and it returns the messages whose time has passed, in order, deterministically.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "dronument/sensors/state_history.hpp"
#include "dronument/sensors/streams.hpp"

namespace dronument {

/// The messages of one poll, per stream (any may be empty). Lidar and depth rows and the IMUs
/// are laid out as the batch functions lay them out.
struct SensorMessages {
  LidarScans lidar;
  RangeReadings range_down, range_up;
  std::vector<ImuReadings> imu;  ///< one per IMU
  DepthImages depth;
};

/// The lidar, the down and up rangefinders, `imu_count` IMUs and the depth camera (when its
/// rate is positive), each with its own random numbers seeded as the batch streams are
/// (seed * 8 + 1 lidar, + 2 down, + 3 up, + 4 ... IMUs, + 7 depth). Over a closed span
/// [t0_s, t1_s) polling step by step gives exactly the batch functions' messages; with
/// t1_s = +inf the streams run on (stamps t0 + k / rate).
class SensorSuite {
 public:
  SensorSuite(const Scene& scene, const SensorSuiteParams& params, uint64_t seed, double t0_s = 0.0,
              double t1_s = std::numeric_limits<double>::infinity());

  /// The messages completed by `t_now_s`: a scan once its revolution has ended (its last pose
  /// knot, one revolution after its stamp), a reading or image at its stamp; at or after t1_s
  /// every remaining message of the span. `source` (a Trajectory or a StateHistory) must reach
  /// `t_now_s` and still hold the oldest time a pending message needs. Throws if `t_now_s` is
  /// not finite or goes back.
  template <typename Source>
  SensorMessages poll(const Source& source, double t_now_s);

  /// The time up to which messages have been returned.
  double t_polled_s() const { return t_polled_; }
  /// The oldest time a pending message needs from the source.
  double t_needed_s() const;

 private:
  template <typename Source>
  void require_covers(const Source& source, double t_now_s) const;

  SensorSuiteParams params_;
  double t1_;
  double t_polled_ = -std::numeric_limits<double>::infinity();
  LidarStream lidar_;
  RangefinderStream down_, up_;
  StampClock imu_clock_;
  Eigen::Index imu_next_ = 0;
  std::vector<ImuStream> imus_;
  std::vector<DepthCameraStream> depth_;  // empty without a depth camera
};

}  // namespace dronument
