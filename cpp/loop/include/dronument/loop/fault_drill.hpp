// SPDX-License-Identifier: BSD-3-Clause
// Faults as data: what breaks in a closed-loop flight, when, how badly and for how long. The
// loop applies them where the real fault would act (the sensor messages, the estimate, the
// battery, a rotor, the desired trajectory); the supervisor only sees their consequences.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "dronument/core/types.hpp"
#include "dronument/sensors/sensor_suite.hpp"

namespace dronument {

enum class FaultKind : int {
  kStreamLoss = 0,     ///< the stream's messages stop
  kStreamFreeze = 1,   ///< messages keep coming with the values of the last one before the onset
  kStreamBlank = 2,    ///< messages keep coming with no valid value (NaN): a blinded sensor
  kEstimateDrift = 3,  ///< the estimate walks off along `direction` at `size` m/s
  kEstimateJump = 4,   ///< the estimate jumps `size` m along `direction` (a false relocalization)
  kEstimateNan = 5,    ///< the estimate is not finite
  kCovarianceGrowth = 6,  ///< the reported position covariance trace grows by `size` m^2/s
  kBatterySag = 7,        ///< a damaged cell: `size` ohm more internal resistance
  kMotorLoss = 8,         ///< rotor `rotor` loses `size` (0..1) of its thrust (a broken blade)
  /// The desired trajectory turns into a straight run along `direction` at `size` m/s from
  /// where the reference is (a planner's or an operator's wrong set-point)
  kReferenceRunaway = 9,
  kStreamRateDrop = 10,  ///< the stream delivers only a `size` (0..1) share of its messages
  /// A false fix inside the localizer: at the onset its fused state, navigator and MCL particles
  /// all jump `size` m along `direction` (unlike kEstimateJump, which the localizer never sees)
  kFalseFix = 11,
};

enum class SensorStream : int { kLidar = 0, kImu = 1, kRangeDown = 2, kRangeUp = 3, kDepth = 4 };

/// One fault. Times are the loop's (the desired trajectory's clock).
struct FaultDrill {
  FaultKind kind = FaultKind::kStreamLoss;
  double onset_s = 0.0;
  double duration_s = std::numeric_limits<double>::infinity();
  /// Kind-specific size: m/s (drift, runaway), m (jump), m^2/s (covariance), ohm (sag), thrust
  /// fraction lost (motor).
  double size = 0.0;
  SensorStream stream = SensorStream::kLidar;  ///< stream faults
  Vec3 direction = Vec3::UnitX();              ///< drift, jump, runaway (normalized on use)
  int rotor = 0;                               ///< motor loss

  bool active(double t_s) const { return t_s >= onset_s && t_s < onset_s + duration_s; }
};

/// Throws std::invalid_argument naming the first field out of range.
void validate(const FaultDrill& fault);
const char* name(FaultKind kind);
const char* name(SensorStream stream);

/// The sensor-stream faults of a flight: remembers each stream's last healthy message (for
/// freezes) and alters the messages of a step in place.
class StreamFaults {
 public:
  /// Applies every active stream fault of `faults` at `t_s` to `messages`.
  void apply(const std::vector<FaultDrill>& faults, double t_s, SensorMessages& messages);

 private:
  std::vector<float> lidar_, depth_;
  std::vector<Vec3> gyro_, accel_;
  long delivered_[5] = {0, 0, 0, 0, 0};  // messages seen per stream during rate drops
  double down_ = std::numeric_limits<double>::quiet_NaN();
  double up_ = std::numeric_limits<double>::quiet_NaN();
  void remember(const SensorMessages& messages);
  void drop_messages(const FaultDrill& fault, SensorMessages& messages);
};

}  // namespace dronument
