// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/sensors/streams.hpp"

#include <cmath>
#include <limits>
#include <string>

#include "dronument/core/check.hpp"
#include "dronument/sensors/state_history.hpp"

namespace dronument {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Mat3 rpy_matrix(const Vec3& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Vec3::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Vec3::UnitX()))
      .toRotationMatrix();
}

void require_range(double lo, double hi, const char* sensor) {
  require(lo >= 0 && hi > lo && std::isfinite(hi),
          std::string(sensor) + ": need 0 <= min_range_m < max_range_m");
}

}  // namespace

Mat3 Mount::R_body_sensor() const {
  return rpy_matrix(rpy_rad);
}

StampClock::StampClock(double t0_s, double t1_s, double rate_hz, const char* sensor)
    : t0_(t0_s),
      rate_(rate_hz),
      count_(std::numeric_limits<Eigen::Index>::max()),
      open_(t1_s == std::numeric_limits<double>::infinity()) {
  require(rate_hz > 0 && std::isfinite(rate_hz),
          std::string(sensor) + ": rate_hz must be positive");
  require(std::isfinite(t0_s) && !std::isnan(t1_s) && t1_s > t0_s,
          std::string(sensor) + ": need t1_s > t0_s");
  if (open_) return;
  // Eigen's LinSpaced(n, t0, t0 + (n - 1) / rate), element by element.
  count_ = std::max<Eigen::Index>(0, Eigen::Index(std::ceil((t1_s - t0_s) * rate_hz - 1e-9)));
  last_ = t0_s + double(count_ - 1) / rate_hz;
  step_ = count_ <= 1 ? 0.0 : (last_ - t0_s) / double(count_ - 1);
  flip_ = std::abs(last_) < std::abs(t0_s);
}

double StampClock::stamp(Eigen::Index k) const {
  if (open_) return t0_ + double(k) / rate_;
  const Eigen::Index size1 = count_ == 1 ? 1 : count_ - 1;
  if (flip_) return k == 0 ? t0_ : last_ - double(size1 - k) * step_;
  return k == size1 ? last_ : t0_ + double(k) * step_;
}

LidarStream::LidarStream(const Scene& scene, const LidarParams& params, double t0_s, double t1_s,
                         uint64_t seed)
    : scene_(scene), params_(params), clock_(t0_s, t1_s, params.rate_hz, "lidar"), rng_(seed) {
  require(params.beams > 0, "lidar: beams must be positive");
  require_range(params.min_range_m, params.max_range_m, "lidar");
  require(params.noise_fraction >= 0 && params.dropout_probability >= 0 &&
              params.dropout_probability < 1,
          "lidar: noise_fraction must be >= 0 and dropout_probability in [0, 1)");
  R_body_sensor_ = params.mount.R_body_sensor();
  const size_t beams = size_t(params.beams);
  d_body_.resize(beams);  // beam directions in the body frame
  for (int i = 0; i < params.beams; ++i) {
    const double angle = angle_min_rad() + i * angle_increment_rad();
    d_body_[size_t(i)] = R_body_sensor_ * Vec3(std::cos(angle), std::sin(angle), 0.0);
  }
  o_world_.resize(beams);
  d_world_.resize(beams);
  range_.resize(beams);
}

// Each beam is measured at its own time and pose: exact poses at knots every kKnot beams
// (2.5 ms apart at the default rate); between knots the beam's origin and direction are
// interpolated linearly (the direction renormalized), which differs from the exact attitude
// by far less than a microradian.
namespace {
constexpr int kKnot = 40;
int knot_count(int beams) {
  return (beams + kKnot - 1) / kKnot + 1;
}
}  // namespace

double LidarStream::end_s(Eigen::Index k) const {
  return clock_.stamp(k) + (knot_count(params_.beams) - 1) * kKnot * time_increment_s();
}

template <typename Source>
void LidarStream::measure(const Source& source, float* out) {
  const double stamp = clock_.stamp(next_++);
  const double ti = time_increment_s();
  const int knots = knot_count(params_.beams);
  knot_o_.resize(size_t(knots));
  knot_R_.resize(size_t(knots));
  for (int j = 0; j < knots; ++j) {
    const BodyState s = source.pose_at(stamp + j * kKnot * ti);
    knot_R_[size_t(j)] = s.R_world_body;
    knot_o_[size_t(j)] = s.p_world + s.R_world_body * params_.mount.p_body_m;
  }
  // A scan in three passes (the same numbers as beam by beam, in tighter loops): the rays,
  // their ranges to the solids, then dust and noise in beam order.
  for (int i = 0; i < params_.beams; ++i) {
    const size_t j = size_t(i / kKnot);
    const double w = double(i % kKnot) / kKnot;
    const Vec3& b = d_body_[size_t(i)];
    d_world_[size_t(i)] = ((1 - w) * (knot_R_[j] * b) + w * (knot_R_[j + 1] * b)).normalized();
    o_world_[size_t(i)] = (1 - w) * knot_o_[j] + w * knot_o_[j + 1];
  }
  const uint8_t pass = material_bit(Material::kGlass) | material_bit(Material::kThin);
  for (int i = 0; i < params_.beams; ++i) {
    const double t = stamp + i * ti;  // each beam at its own time
    range_[size_t(i)] =
        scene_.solid_range(o_world_[size_t(i)], d_world_[size_t(i)], params_.max_range_m, t, pass);
  }
  for (int i = 0; i < params_.beams; ++i) {
    double r = scene_.with_dust(range_[size_t(i)], params_.max_range_m, rng_);
    if (std::isfinite(r)) r += rng_.normal() * params_.noise_fraction * r;
    if (r < params_.min_range_m || rng_.chance(params_.dropout_probability)) r = kNaN;
    out[i] = float(r);
  }
}

RangefinderStream::RangefinderStream(const Scene& scene, const RangefinderParams& params,
                                     double t0_s, double t1_s, uint64_t seed)
    : scene_(scene),
      params_(params),
      clock_(t0_s, t1_s, params.rate_hz, "rangefinder"),
      rng_(seed) {
  require_range(params.min_range_m, params.max_range_m, "rangefinder");
  require(params.noise_m >= 0, "rangefinder: noise_m must be >= 0");
  axis_body_ = params.mount.R_body_sensor() * Vec3(0, 0, params.up ? 1.0 : -1.0);
}

template <typename Source>
double RangefinderStream::measure(const Source& source) {
  const BodyState s = source.pose_at(clock_.stamp(next_++));
  const Vec3 o = s.p_world + s.R_world_body * params_.mount.p_body_m;
  double r = scene_.cast(o, s.R_world_body * axis_body_, params_.max_range_m, s.t_s,
                         material_bit(Material::kGlass), rng_);
  r = std::isfinite(r) ? r + rng_.normal() * params_.noise_m : kNaN;
  return r < params_.min_range_m || r > params_.max_range_m ? kNaN : r;
}

ImuStream::ImuStream(const ImuParams& params, double t0_s, double t1_s, uint64_t seed)
    : params_(params), clock_(t0_s, t1_s, params.rate_hz, "imu"), rng_(seed) {
  require(params.gyro_noise_density >= 0 && params.accel_noise_density >= 0 &&
              params.gyro_bias_walk >= 0 && params.accel_bias_walk >= 0 &&
              params.gyro_bias_initial >= 0 && params.accel_bias_initial >= 0 &&
              params.misalignment_rad >= 0,
          "imu: noise, bias and misalignment parameters must be >= 0");
  R_body_imu_ =
      rpy_matrix(Vec3(rng_.normal(), rng_.normal(), rng_.normal()) * params.misalignment_rad);
  R_imu_body_ = R_body_imu_.transpose();
  bg_ = Vec3(rng_.normal(), rng_.normal(), rng_.normal());
  ba_ = Vec3(rng_.normal(), rng_.normal(), rng_.normal());
  bg_ *= params.gyro_bias_initial;
  ba_ *= params.accel_bias_initial;
}

ImuSample ImuStream::measure(const BodyState& s) {
  ++next_;
  const double dt = 1.0 / params_.rate_hz;
  const double sg = params_.gyro_noise_density * std::sqrt(params_.rate_hz);
  const double sa = params_.accel_noise_density * std::sqrt(params_.rate_hz);
  const Vec3 wg(rng_.normal(), rng_.normal(), rng_.normal()),
      wa(rng_.normal(), rng_.normal(), rng_.normal());
  ImuSample out;
  out.gyro_rps = R_imu_body_ * s.omega_body + bg_ + sg * wg;
  out.accel_mps2 = R_imu_body_ * s.specific_force_body + ba_ + sa * wa;
  out.gyro_bias_rps = bg_;
  out.accel_bias_mps2 = ba_;
  bg_ += params_.gyro_bias_walk * std::sqrt(dt) * Vec3(rng_.normal(), rng_.normal(), rng_.normal());
  ba_ +=
      params_.accel_bias_walk * std::sqrt(dt) * Vec3(rng_.normal(), rng_.normal(), rng_.normal());
  return out;
}

std::vector<Vec3> depth_pixel_rays_body(const DepthCameraParams& params,
                                        std::vector<double>* axial) {
  const Mat3 R_bs = params.mount.R_body_sensor();
  const double fx = 0.5 * params.width / std::tan(0.5 * params.hfov_rad);
  const double fy = 0.5 * params.height / std::tan(0.5 * params.vfov_rad);
  // Pixel rays in the body frame and their length along the optical axis (sensor +x; image u
  // to the right, -y; v downwards, -z).
  std::vector<Vec3> rays(size_t(params.width * params.height));
  if (axial) axial->resize(rays.size());
  for (int v = 0; v < params.height; ++v) {
    for (int u = 0; u < params.width; ++u) {
      const Vec3 ray(1.0, -(u + 0.5 - 0.5 * params.width) / fx,
                     -(v + 0.5 - 0.5 * params.height) / fy);
      rays[size_t(v * params.width + u)] = R_bs * ray.normalized();
      if (axial) (*axial)[size_t(v * params.width + u)] = 1.0 / ray.norm();
    }
  }
  return rays;
}

DepthCameraStream::DepthCameraStream(const Scene& scene, const DepthCameraParams& params,
                                     double t0_s, double t1_s, uint64_t seed)
    : scene_(scene),
      params_(params),
      clock_(t0_s, t1_s, params.rate_hz, "depth camera"),
      rng_(seed) {
  require(params.width > 0 && params.height > 0, "depth camera: width and height must be positive");
  require(params.hfov_rad > 0 && params.hfov_rad < M_PI && params.vfov_rad > 0 &&
              params.vfov_rad < M_PI,
          "depth camera: fields of view must lie in (0, pi)");
  require_range(params.min_range_m, params.max_range_m, "depth camera");
  d_body_ = depth_pixel_rays_body(params, &axial_);
  d_world_.resize(size_t(pixels()));
  range_.resize(size_t(pixels()));
}

template <typename Source>
void DepthCameraStream::measure(const Source& source, float* out) {
  const BodyState s = source.pose_at(clock_.stamp(next_++));
  const Vec3 o = s.p_world + s.R_world_body * params_.mount.p_body_m;
  const int n = pixels();
  // Rays, ranges to the solids, then dust and noise in pixel order (as the lidar does).
  for (int i = 0; i < n; ++i) d_world_[size_t(i)] = s.R_world_body * d_body_[size_t(i)];
  for (int i = 0; i < n; ++i) {
    range_[size_t(i)] = scene_.solid_range(o, d_world_[size_t(i)], params_.max_range_m, s.t_s,
                                           material_bit(Material::kGlass));
  }
  for (int i = 0; i < n; ++i) {
    const double r = scene_.with_dust(range_[size_t(i)], params_.max_range_m, rng_);
    double depth = std::isfinite(r) ? r * axial_[size_t(i)] : kNaN;  // along the optical axis
    if (std::isfinite(depth)) depth += rng_.normal() * params_.noise_fraction * depth;
    out[i] = float(depth < params_.min_range_m ? kNaN : depth);
  }
}

// The two sources of true states: a prescribed trajectory and the recorded history of a flight.
#define DRONUMENT_STREAMS_FOR(Source)                                \
  template void LidarStream::measure<Source>(const Source&, float*); \
  template double RangefinderStream::measure<Source>(const Source&); \
  template void DepthCameraStream::measure<Source>(const Source&, float*);
DRONUMENT_STREAMS_FOR(Trajectory)
DRONUMENT_STREAMS_FOR(StateHistory)
#undef DRONUMENT_STREAMS_FOR

}  // namespace dronument
