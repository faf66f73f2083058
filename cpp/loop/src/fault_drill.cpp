// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/loop/fault_drill.hpp"

#include <cmath>
#include <stdexcept>

#include "dronument/core/check.hpp"

namespace dronument {

const char* name(FaultKind kind) {
  switch (kind) {
    case FaultKind::kStreamLoss:
      return "stream_loss";
    case FaultKind::kStreamFreeze:
      return "stream_freeze";
    case FaultKind::kStreamBlank:
      return "stream_blank";
    case FaultKind::kEstimateDrift:
      return "estimate_drift";
    case FaultKind::kEstimateJump:
      return "estimate_jump";
    case FaultKind::kEstimateNan:
      return "estimate_nan";
    case FaultKind::kCovarianceGrowth:
      return "covariance_growth";
    case FaultKind::kBatterySag:
      return "battery_sag";
    case FaultKind::kMotorLoss:
      return "motor_loss";
    case FaultKind::kReferenceRunaway:
      return "reference_runaway";
    case FaultKind::kStreamRateDrop:
      return "stream_rate_drop";
    case FaultKind::kFalseFix:
      return "false_fix";
  }
  return "unknown";
}

const char* name(SensorStream stream) {
  switch (stream) {
    case SensorStream::kLidar:
      return "lidar";
    case SensorStream::kImu:
      return "imu";
    case SensorStream::kRangeDown:
      return "range_down";
    case SensorStream::kRangeUp:
      return "range_up";
    case SensorStream::kDepth:
      return "depth";
  }
  return "unknown";
}

void validate(const FaultDrill& f) {
  const std::string who = std::string("fault ") + name(f.kind) + ": ";
  require(std::isfinite(f.onset_s), who + "onset_s must be finite");
  require(f.duration_s > 0.0 && !std::isnan(f.duration_s), who + "duration_s must be positive");
  require(std::isfinite(f.size) && f.size >= 0.0, who + "size must be finite and >= 0");
  switch (f.kind) {
    case FaultKind::kEstimateDrift:
    case FaultKind::kEstimateJump:
    case FaultKind::kFalseFix:
    case FaultKind::kReferenceRunaway:
      require(f.direction.allFinite() && f.direction.norm() > 1e-9,
              who + "direction must be a finite non-zero vector");
      require(f.size > 0.0, who + "size must be positive");
      break;
    case FaultKind::kMotorLoss:
      require(f.size <= 1.0, who + "size (the thrust fraction lost) must be in [0, 1]");
      require(f.rotor >= 0, who + "rotor must be >= 0");
      break;
    case FaultKind::kStreamRateDrop:
      require(f.size > 0.0 && f.size <= 1.0, who + "size (the share kept) must be in (0, 1]");
      break;
    case FaultKind::kStreamBlank:
      require(f.stream != SensorStream::kImu,
              who + "an IMU does not go blank (use stream_loss or stream_freeze)");
      break;
    default:
      break;
  }
}

void StreamFaults::remember(const SensorMessages& m) {
  if (const Eigen::Index n = m.lidar.stamp_s.size(); n > 0) {
    lidar_.resize(size_t(m.lidar.range_m.cols()));
    for (Eigen::Index k = 0; k < m.lidar.range_m.cols(); ++k)
      lidar_[size_t(k)] = m.lidar.range_m(n - 1, k);
  }
  if (const Eigen::Index n = m.depth.stamp_s.size(); n > 0) {
    depth_.resize(size_t(m.depth.depth_m.cols()));
    for (Eigen::Index k = 0; k < m.depth.depth_m.cols(); ++k)
      depth_[size_t(k)] = m.depth.depth_m(n - 1, k);
  }
  if (!m.imu.empty() && m.imu[0].stamp_s.size() > 0) {
    gyro_.resize(m.imu.size());
    accel_.resize(m.imu.size());
    for (size_t i = 0; i < m.imu.size(); ++i) {
      const Eigen::Index k = m.imu[i].stamp_s.size() - 1;
      gyro_[i] = m.imu[i].gyro_rps.row(k).transpose();
      accel_[i] = m.imu[i].accel_mps2.row(k).transpose();
    }
  }
  if (const Eigen::Index n = m.range_down.stamp_s.size(); n > 0)
    down_ = m.range_down.range_m[n - 1];
  if (const Eigen::Index n = m.range_up.stamp_s.size(); n > 0) up_ = m.range_up.range_m[n - 1];
}

// Keeps the messages whose running count crosses a whole multiple of 1 / size (the share kept).
void StreamFaults::drop_messages(const FaultDrill& f, SensorMessages& m) {
  const int s = int(f.stream);
  auto keep = [&](Eigen::Index n) {
    std::vector<Eigen::Index> kept;
    for (Eigen::Index k = 0; k < n; ++k) {
      const long before = long(std::floor(double(delivered_[s]) * f.size));
      ++delivered_[s];
      if (long(std::floor(double(delivered_[s]) * f.size)) > before) kept.push_back(k);
    }
    return kept;
  };
  auto rows = [](auto& matrix, const std::vector<Eigen::Index>& kept) {
    const auto copy = matrix;
    matrix.resize(Eigen::Index(kept.size()), copy.cols());
    for (size_t i = 0; i < kept.size(); ++i) matrix.row(Eigen::Index(i)) = copy.row(kept[i]);
  };
  auto entries = [](VecX& v, const std::vector<Eigen::Index>& kept) {
    const VecX copy = v;
    v.resize(Eigen::Index(kept.size()));
    for (size_t i = 0; i < kept.size(); ++i) v[Eigen::Index(i)] = copy[kept[i]];
  };
  switch (f.stream) {
    case SensorStream::kLidar: {
      const auto kept = keep(m.lidar.stamp_s.size());
      rows(m.lidar.range_m, kept);
      entries(m.lidar.stamp_s, kept);
      break;
    }
    case SensorStream::kDepth: {
      const auto kept = keep(m.depth.stamp_s.size());
      rows(m.depth.depth_m, kept);
      entries(m.depth.stamp_s, kept);
      break;
    }
    case SensorStream::kImu: {
      const auto kept = keep(m.imu.empty() ? 0 : m.imu[0].stamp_s.size());
      for (ImuReadings& r : m.imu) {
        rows(r.gyro_rps, kept);
        rows(r.accel_mps2, kept);
        entries(r.stamp_s, kept);
      }
      break;
    }
    case SensorStream::kRangeDown:
    case SensorStream::kRangeUp: {
      RangeReadings& r = f.stream == SensorStream::kRangeDown ? m.range_down : m.range_up;
      const auto kept = keep(r.stamp_s.size());
      entries(r.range_m, kept);
      entries(r.stamp_s, kept);
      break;
    }
  }
}

void StreamFaults::apply(const std::vector<FaultDrill>& faults, double t_s, SensorMessages& m) {
  const float nan_f = std::numeric_limits<float>::quiet_NaN();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  bool touched[5] = {false, false, false, false, false};
  for (const FaultDrill& f : faults) {
    if (f.kind == FaultKind::kStreamRateDrop && f.active(t_s)) {
      drop_messages(f, m);
      continue;
    }
    if (f.kind != FaultKind::kStreamLoss && f.kind != FaultKind::kStreamFreeze &&
        f.kind != FaultKind::kStreamBlank)
      continue;
    if (!f.active(t_s)) continue;
    touched[int(f.stream)] = true;
    const bool loss = f.kind == FaultKind::kStreamLoss, blank = f.kind == FaultKind::kStreamBlank;
    switch (f.stream) {
      case SensorStream::kLidar:
        if (loss) {
          m.lidar.stamp_s.resize(0);
          m.lidar.range_m.resize(0, m.lidar.range_m.cols());
        } else {
          for (Eigen::Index r = 0; r < m.lidar.range_m.rows(); ++r)
            for (Eigen::Index k = 0; k < m.lidar.range_m.cols(); ++k)
              m.lidar.range_m(r, k) = blank || lidar_.empty() ? nan_f : lidar_[size_t(k)];
        }
        break;
      case SensorStream::kDepth:
        if (loss) {
          m.depth.stamp_s.resize(0);
          m.depth.depth_m.resize(0, m.depth.depth_m.cols());
        } else {
          for (Eigen::Index r = 0; r < m.depth.depth_m.rows(); ++r)
            for (Eigen::Index k = 0; k < m.depth.depth_m.cols(); ++k)
              m.depth.depth_m(r, k) = blank || depth_.empty() ? nan_f : depth_[size_t(k)];
        }
        break;
      case SensorStream::kImu:
        for (size_t i = 0; i < m.imu.size(); ++i) {
          ImuReadings& r = m.imu[i];
          if (loss) {
            r.stamp_s.resize(0);
            r.gyro_rps.resize(0, 3);
            r.accel_mps2.resize(0, 3);
          } else if (i < gyro_.size()) {
            for (Eigen::Index k = 0; k < r.stamp_s.size(); ++k) {
              r.gyro_rps.row(k) = gyro_[i].transpose();
              r.accel_mps2.row(k) = accel_[i].transpose();
            }
          }
        }
        break;
      case SensorStream::kRangeDown:
      case SensorStream::kRangeUp: {
        const bool down = f.stream == SensorStream::kRangeDown;
        RangeReadings& r = down ? m.range_down : m.range_up;
        if (loss) {
          r.stamp_s.resize(0);
          r.range_m.resize(0);
        } else {
          r.range_m.setConstant(blank ? nan : (down ? down_ : up_));
        }
        break;
      }
    }
  }
  // Healthy streams' newest values are what a later freeze repeats.
  SensorMessages healthy;
  if (!touched[0]) healthy.lidar = m.lidar;
  if (!touched[1]) healthy.imu = m.imu;
  if (!touched[2]) healthy.range_down = m.range_down;
  if (!touched[3]) healthy.range_up = m.range_up;
  if (!touched[4]) healthy.depth = m.depth;
  remember(healthy);
}

}  // namespace dronument
