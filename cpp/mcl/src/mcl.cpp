// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/mcl/mcl.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Low-variance (systematic) resampling: `count` indices drawn from normalized weights `w`.
std::vector<uint32_t> low_variance(const std::vector<double>& w, size_t count, Rng& rng) {
  std::vector<uint32_t> pick(count);
  if (count == 0) return pick;
  const double step = 1.0 / double(count);
  double u = rng.uniform() * step, c = w[0];
  size_t i = 0;
  for (size_t m = 0; m < count; ++m, u += step) {
    while (u > c && i + 1 < w.size()) c += w[++i];
    pick[m] = uint32_t(i);
  }
  return pick;
}

uint64_t bin_key(double x, double y, double z, double yaw, const MclParams& p) {
  const auto q = [](double v, double size) {
    return uint64_t(int64_t(std::floor(v / size)) & 0xFFFF);
  };
  return q(x, p.bin_xy_m) | q(y, p.bin_xy_m) << 16 | q(z, p.bin_z_m) << 32 |
         q(wrap_angle(yaw) + M_PI, p.bin_yaw_rad) << 48;
}

}  // namespace

MonteCarloLocalizer::MonteCarloLocalizer(const OccupancyMap& map, const MclParams& params,
                                         uint64_t seed)
    : map_(map), params_(params), field_(map, params.field), rng_(seed) {
  require(params.min_particles >= 1 && params.max_particles >= params.min_particles,
          "mcl: need 1 <= min_particles <= max_particles");
  require(params.max_particles <= kMaxParticles && params.search_min_particles >= 0 &&
              params.search_min_particles <= kMaxParticles,
          "mcl: max_particles and search_min_particles may be at most " +
              std::to_string(kMaxParticles) + " (kMaxParticles)");
  require(params.kld_epsilon > 0 && params.kld_z > 0,
          "mcl: kld_epsilon and kld_z must be positive");
  require(params.bin_xy_m > 0 && params.bin_z_m > 0 && params.bin_yaw_rad > 0,
          "mcl: bin_xy_m, bin_z_m and bin_yaw_rad must be positive");
  require(params.alpha_slow >= 0 && params.alpha_fast > params.alpha_slow && params.alpha_fast <= 1,
          "mcl: need 0 <= alpha_slow < alpha_fast <= 1");
  require(params.likelihood_exponent > 0, "mcl: likelihood_exponent must be positive");
  require(params.sigma_search_m >= params.field.sigma_hit_m,
          "mcl: sigma_search_m must be >= field sigma_hit_m");
  require(params.resample_threshold > 0 && params.resample_threshold <= 1,
          "mcl: resample_threshold must lie in (0, 1]");
  require(params.injection_cap >= 0 && params.injection_cap <= 1,
          "mcl: injection_cap must lie in [0, 1]");
  flight_space_ = field_.flight_space(params.clearance_m, params.min_height_m, params.max_height_m);
}

int MonteCarloLocalizer::kld_bound(int bins, double epsilon, double z) {
  if (bins <= 1) return 1;
  // KLD-sampling bound (Fox 2003), with the Wilson-Hilferty approximation of the chi-square
  // quantile.
  const double k = bins - 1, a = 2.0 / (9.0 * k);
  return int(std::ceil(k / (2.0 * epsilon) * std::pow(1.0 - a + std::sqrt(a) * z, 3)));
}

void MonteCarloLocalizer::sample_free(size_t i, double z_down_m) {
  for (int attempt = 0; attempt < 20; ++attempt) {
    const uint32_t cell =
        flight_space_[size_t(rng_.uniform() * double(flight_space_.size())) % flight_space_.size()];
    const double r = field_.resolution_m();
    Vec3 p = field_.center_of(cell) +
             Vec3(rng_.uniform(-0.5, 0.5), rng_.uniform(-0.5, 0.5), rng_.uniform(-0.5, 0.5)) * r;
    if (std::isfinite(z_down_m)) {  // height from the down rangefinder above the floor below
      const double floor = field_.floor_below(p, params_.max_height_m);
      if (!std::isfinite(floor)) continue;
      p.z() = floor + z_down_m + rng_.normal() * params_.range_proposal_sigma_m;
      if (field_.position_penalty(p) != 0.0f) continue;
    }
    x_[i] = p.x();
    y_[i] = p.y();
    z_[i] = p.z();
    yaw_[i] = rng_.uniform(-M_PI, M_PI);
    return;
  }
  const Vec3 p = field_.center_of(
      flight_space_[size_t(rng_.uniform() * double(flight_space_.size())) % flight_space_.size()]);
  x_[i] = p.x();
  y_[i] = p.y();
  z_[i] = p.z();
  yaw_[i] = rng_.uniform(-M_PI, M_PI);
}

void MonteCarloLocalizer::init_global(int particles, double z_down_m) {
  require(particles >= 1, "mcl: init_global needs at least one particle");
  const size_t n = size_t(particles);
  x_.assign(n, 0);
  y_.assign(n, 0);
  z_.assign(n, 0);
  yaw_.assign(n, 0);
  w_.assign(n, 1.0 / double(n));
  for (size_t i = 0; i < n; ++i) sample_free(i, z_down_m);
  estimate_ = {};
  estimate_.status = MclStatus::kSearching;
  estimate_.particles = particles;
  have_estimate_ = false;
  was_converged_ = false;
  low_ratio_updates_ = 0;
  tight_updates_ = 0;
  low_fit_updates_ = 0;
}

void MonteCarloLocalizer::init_pose(const Pose4& pose, const Eigen::Vector4d& sigma,
                                    int particles) {
  require(particles >= 1, "mcl: init_pose needs at least one particle");
  require(pose.p.allFinite() && std::isfinite(pose.yaw) && sigma.allFinite() &&
              (sigma.array() >= 0).all(),
          "mcl: init_pose needs a finite pose and finite sigmas >= 0");
  const size_t n = size_t(particles);
  x_.resize(n);
  y_.resize(n);
  z_.resize(n);
  yaw_.resize(n);
  w_.assign(n, 1.0 / double(n));
  for (size_t i = 0; i < n; ++i) {
    x_[i] = pose.p.x() + sigma[0] * rng_.normal();
    y_[i] = pose.p.y() + sigma[1] * rng_.normal();
    z_[i] = pose.p.z() + sigma[2] * rng_.normal();
    yaw_[i] = wrap_angle(pose.yaw + sigma[3] * rng_.normal());
  }
  estimate_ = {};
  estimate_.status = MclStatus::kSearching;
  have_estimate_ = false;
  was_converged_ = false;
  low_ratio_updates_ = 0;
  tight_updates_ = 0;
  low_fit_updates_ = 0;
  compute_estimate();
}

void MonteCarloLocalizer::predict(const Pose4& delta, double dt_s) {
  require(delta.p.allFinite() && std::isfinite(delta.yaw) && std::isfinite(dt_s) && dt_s >= 0,
          "mcl: predict needs a finite odometry increment and dt_s >= 0");
  const MotionNoise& m = params_.motion;
  const double dxy = delta.p.head<2>().norm(), dyaw = std::abs(delta.yaw),
               dz = std::abs(delta.p.z());
  const double s_xy =
      std::sqrt(std::pow(m.xy_per_m * dxy, 2) + m.xy_per_sqrt_s * m.xy_per_sqrt_s * dt_s);
  const double s_z =
      std::sqrt(std::pow(m.z_per_m * (dz + dxy), 2) + m.z_per_sqrt_s * m.z_per_sqrt_s * dt_s);
  const double s_yaw =
      std::sqrt(std::pow(m.yaw_per_rad * dyaw, 2) + std::pow(m.yaw_per_m * dxy, 2) +
                m.yaw_per_sqrt_s * m.yaw_per_sqrt_s * dt_s);
  for (size_t i = 0; i < x_.size(); ++i) {
    const double ex = delta.p.x() + s_xy * rng_.normal(), ey = delta.p.y() + s_xy * rng_.normal();
    const double c = std::cos(yaw_[i]), s = std::sin(yaw_[i]);
    x_[i] += c * ex - s * ey;
    y_[i] += s * ex + c * ey;
    z_[i] += delta.p.z() + s_z * rng_.normal();
    yaw_[i] = wrap_angle(yaw_[i] + delta.yaw + s_yaw * rng_.normal());
  }
}

double MonteCarloLocalizer::beam_log_likelihood(const BeamSet& beams, size_t i) const {
  const BeamModelParams& b = params_.beam;
  const double max_r = params_.beam_max_range_m;
  const double c = std::cos(yaw_[i]), s = std::sin(yaw_[i]);
  const Vec3 base(x_[i], y_[i], z_[i]);
  const auto rotate = [&](const Vec3& v) {
    return Vec3(c * v.x() - s * v.y(), s * v.x() + c * v.y(), v.z());
  };
  const double norm = 1.0 / (std::sqrt(2.0 * M_PI) * b.sigma_hit_m);
  double ll = field_.position_penalty(base);
  for (size_t j = 0; j < beams.size(); ++j) {
    const Vec3 o = base + rotate(beams.offset_h[j]), d = rotate(beams.dir_h[j]);
    double expected;
    if (params_.model == ObservationModel::kBeamOctomap) {
      octomap::point3d end;
      const bool hit = map_.tree().castRay(
          octomap::point3d(float(o.x()), float(o.y()), float(o.z())),
          octomap::point3d(float(d.x()), float(d.y()), float(d.z())), end, true, max_r);
      expected = hit ? (Vec3(end.x(), end.y(), end.z()) - o).norm() : max_r;
    } else {
      expected = std::min(map_.ray_caster().cast(o, d, max_r), max_r);
    }
    const double z = std::min(beams.range_m[j], max_r);
    const double e = (z - expected) / b.sigma_hit_m;
    double p = b.z_hit * norm * std::exp(-0.5 * e * e) + b.z_rand / max_r;
    if (z < expected)
      p += b.z_short * b.lambda_short * std::exp(-b.lambda_short * z) /
           (1.0 - std::exp(-b.lambda_short * expected));
    if (z >= max_r) p += b.z_max;
    ll += beams.weight[j] * std::log(p);
  }
  return ll;
}

void MonteCarloLocalizer::weigh(const BeamSet& beams, std::vector<double>& log_w) const {
  const size_t n = x_.size();
  log_w.resize(n);
  if (params_.model != ObservationModel::kLikelihoodField) {
    for (size_t i = 0; i < n; ++i) log_w[i] = beam_log_likelihood(beams, i);
    return;
  }
  // Endpoints in the heading frame, flat arrays; beams without a return carry no information
  // in the likelihood field (Thrun et al.) and are skipped.
  std::vector<float> ex, ey, ez, ew;
  for (size_t j = 0; j < beams.size(); ++j) {
    if (!std::isfinite(beams.range_m[j])) continue;
    const Vec3 e = beams.offset_h[j] + beams.range_m[j] * beams.dir_h[j];
    ex.push_back(float(e.x()));
    ey.push_back(float(e.y()));
    ez.push_back(float(e.z()));
    ew.push_back(beams.weight[j]);
  }
  const auto& table = field_.table();
  const Vec3 o = field_.origin_m();
  const float inv = float(1.0 / field_.resolution_m());
  const Vec3i dims = field_.dims();
  const float nx = float(dims.x()), ny = float(dims.y()), nz = float(dims.z());
  const uint8_t* codes = field_.codes().data();
  const size_t sx = size_t(dims.x()), sxy = size_t(dims.x()) * size_t(dims.y());
  const size_t m = ex.size();
  for (size_t i = 0; i < n; ++i) {
    const float c = float(std::cos(yaw_[i])), s = float(std::sin(yaw_[i]));
    // Grid coordinates of the particle; each endpoint adds its rotated offset in voxels.
    const float gx = float((x_[i] - o.x())) * inv, gy = float((y_[i] - o.y())) * inv,
                gz = float((z_[i] - o.z())) * inv;
    const float cs = c * inv, ss = s * inv;
    float ll = 0.0f;
    for (size_t j = 0; j < m; ++j) {
      const float fx = gx + cs * ex[j] - ss * ey[j], fy = gy + ss * ex[j] + cs * ey[j],
                  fz = gz + inv * ez[j];
      uint8_t code = LikelihoodField::kUnknownCode;
      if (fx >= 0 && fy >= 0 && fz >= 0 && fx < nx && fy < ny && fz < nz) {
        code = codes[size_t(fz) * sxy + size_t(fy) * sx + size_t(fx)];
      }
      ll += ew[j] * table[code];
    }
    log_w[i] = double(ll) + field_.position_penalty(Vec3(x_[i], y_[i], z_[i]));
  }
}

std::vector<double> MonteCarloLocalizer::log_likelihoods(const BeamSet& beams) const {
  require(beams.size() > 0, "mcl: the observation has no beams");
  std::vector<double> log_w;
  weigh(beams, log_w);
  return log_w;
}

double MonteCarloLocalizer::tempering(const std::vector<double>& log_w, double top) const {
  // Largest exponent <= likelihood_exponent whose weights keep the effective sample size
  // (sum w)^2 / sum w^2 above min_ess_share of the particles (bisection; ESS falls with beta).
  std::vector<float> gap(log_w.size()), prior(log_w.size());
  for (size_t i = 0; i < log_w.size(); ++i) {
    gap[i] = float(log_w[i] - top);
    prior[i] = float(w_[i]);
  }
  const auto ess_share = [&](double beta) {
    float s = 0.0f, s2 = 0.0f;
    const float b = float(beta);
    for (size_t i = 0; i < gap.size(); ++i) {
      const float w = prior[i] * std::exp(b * gap[i]);
      s += w;
      s2 += w * w;
    }
    return s2 > 0 ? double(s) * double(s) / double(s2) / double(gap.size()) : 0.0;
  };
  const double beta_max = estimate_.status == MclStatus::kConverged
                              ? params_.likelihood_exponent
                              : std::min(params_.search_exponent, params_.likelihood_exponent);
  if (params_.min_ess_share <= 0 || ess_share(beta_max) >= params_.min_ess_share) return beta_max;
  double lo = 0.0, hi = beta_max;
  for (int k = 0; k < 8; ++k) {  // beta to 1/256 of its maximum
    const double mid = 0.5 * (lo + hi);
    (ess_share(mid) >= params_.min_ess_share ? lo : hi) = mid;
  }
  return lo;
}

int MonteCarloLocalizer::count_bins(const std::vector<uint32_t>& pick) const {
  std::vector<uint64_t> keys;
  keys.reserve(pick.size());
  uint32_t last = std::numeric_limits<uint32_t>::max();
  for (uint32_t i : pick) {
    if (i == last) continue;  // copies of one particle share its bin
    last = i;
    keys.push_back(bin_key(x_[i], y_[i], z_[i], yaw_[i], params_));
  }
  std::sort(keys.begin(), keys.end());
  return int(std::unique(keys.begin(), keys.end()) - keys.begin());
}

namespace {

void check_beams(const BeamSet& beams) {
  require(beams.size() > 0, "mcl: the observation has no beams");
  for (size_t j = 0; j < beams.size(); ++j) {
    require(beams.offset_h[j].allFinite() && beams.dir_h[j].allFinite() &&
                !std::isnan(beams.range_m[j]) && beams.range_m[j] >= 0 &&
                std::isfinite(beams.weight[j]),
            "mcl: beam " + std::to_string(j) +
                " has a NaN or negative value (drop invalid readings before the update)");
  }
}

// Likelihood width from the current spread (see MclParams::sigma_search_m).
double likelihood_width(const MclEstimate& e, const MclParams& params) {
  const double spread = std::sqrt(0.5 * (e.covariance(0, 0) + e.covariance(1, 1)));
  return std::clamp(e.cluster_weight >= 0.5 ? spread : params.sigma_search_m,
                    params.field.sigma_hit_m, params.sigma_search_m);
}

// The beams' total weight (those the observation model uses), at least 1: a particle's
// log-likelihood over it is its mean per-beam log-likelihood.
double beam_weight(const BeamSet& beams, ObservationModel model) {
  double total_weight = 0.0;
  for (size_t j = 0; j < beams.size(); ++j) {
    if (std::isfinite(beams.range_m[j]) || model != ObservationModel::kLikelihoodField)
      total_weight += beams.weight[j];
  }
  return std::max(total_weight, 1.0);
}

// Weights times the tempered likelihoods exp(beta (log_w - top)), normalized (uniform when
// they vanish). Returns the prior-weighted mean per-beam likelihood, in (0, 1], and sets `fit`
// to the posterior-weighted one.
double reweigh(std::vector<double>& w, const std::vector<double>& log_w, double beta, double top,
               double total_weight, double& fit) {
  double sum = 0.0, w_avg = 0.0;
  for (size_t i = 0; i < log_w.size(); ++i) {
    w_avg += w[i] * std::exp(log_w[i] / total_weight);
    w[i] *= std::exp(beta * (log_w[i] - top));
    sum += w[i];
  }
  if (!(sum > 0) || !std::isfinite(sum)) std::fill(w.begin(), w.end(), 1.0);
  sum = std::accumulate(w.begin(), w.end(), 0.0);
  fit = 0.0;
  for (size_t i = 0; i < w.size(); ++i) {
    w[i] /= sum;
    fit += w[i] * std::exp(log_w[i] / total_weight);
  }
  return w_avg;
}

// Effective sample size 1 / sum w^2 of normalized weights.
double effective_size(const std::vector<double>& w) {
  double sum_sq = 0.0;
  for (double v : w) sum_sq += v * v;
  return 1.0 / sum_sq;
}

}  // namespace

const MclEstimate& MonteCarloLocalizer::update(const BeamSet& beams, double z_down_m) {
  require(!x_.empty(), "mcl: initialize (init_global or init_pose) before update");
  check_beams(beams);
  const double sigma = likelihood_width(estimate_, params_);
  if (std::abs(sigma - field_.sigma_m()) > 0.05 * field_.sigma_m()) field_.set_sigma(sigma);
  std::vector<double> log_w;
  weigh(beams, log_w);
  // Weights: tempered likelihood times prior weight, normalized with the maximum taken out.
  const double total_weight = beam_weight(beams, params_.model);
  const double top = *std::max_element(log_w.begin(), log_w.end());
  const double beta = tempering(log_w, top);
  MclEstimate& e = estimate_;
  e.exponent = beta;
  const double w_avg = reweigh(w_, log_w, beta, top, total_weight, e.fit);
  // Augmented MCL (Thrun et al., "Probabilistic Robotics", table 8.3): short- and long-term
  // averages of the observation likelihood.
  if (e.w_slow <= 0.0) e.w_slow = e.w_fast = w_avg;
  e.w_slow += params_.alpha_slow * (w_avg - e.w_slow);
  e.w_fast += params_.alpha_fast * (w_avg - e.w_fast);
  compute_estimate();
  const double ratio = e.w_slow > 0 ? e.w_fast / e.w_slow : 1.0;
  e.injected = 0;
  if (effective_size(w_) < params_.resample_threshold * double(w_.size()) || ratio < 1.0)
    resample(w_, z_down_m);
  return estimate_;
}

void MonteCarloLocalizer::resample(const std::vector<double>& w, double z_down_m) {
  // KLD-sampling bound (Fox 2003): particles for the bins the resampled set would occupy,
  // counted on a support drawn by the same resampling, grown until it is at least twice the
  // bound it implies.
  const int floor = estimate_.status == MclStatus::kConverged
                        ? params_.min_particles
                        : std::max(params_.min_particles, params_.search_min_particles);
  size_t draws = std::min(size_t(params_.max_particles), std::max<size_t>(4 * w.size(), 2000));
  int bound = 0;
  for (;;) {
    const auto support = low_variance(w, draws, rng_);
    bound = kld_bound(count_bins(support), params_.kld_epsilon, params_.kld_z);
    if (2 * size_t(bound) <= draws || draws >= size_t(params_.max_particles)) break;
    draws = std::min(size_t(params_.max_particles), 4 * size_t(bound));
  }
  const int m = std::clamp(bound, std::min(floor, params_.max_particles), params_.max_particles);
  const double ratio = estimate_.w_slow > 0 ? estimate_.w_fast / estimate_.w_slow : 1.0;
  const int cap = int(params_.injection_cap * m);
  // Random particles: a share max(0, 1 - w_fast / w_slow) of them (Augmented MCL).
  const int random = std::min(cap, int(m * std::max(0.0, 1.0 - ratio)));
  const int at_estimate = have_estimate_ ? std::min(params_.static_injection, cap - random) : 0;
  const auto keep = low_variance(w, size_t(m - random - at_estimate), rng_);
  const size_t count = static_cast<size_t>(m);
  std::vector<double> x(count), y(count), z(count), yaw(count);
  for (size_t k = 0; k < keep.size(); ++k) {
    x[k] = x_[keep[k]];
    y[k] = y_[keep[k]];
    z[k] = z_[keep[k]];
    yaw[k] = yaw_[keep[k]];
  }
  x_.swap(x);
  y_.swap(y);
  z_.swap(z);
  yaw_.swap(yaw);
  size_t i = keep.size();
  for (int k = 0; k < random; ++k, ++i) sample_free(i, z_down_m);
  for (int k = 0; k < at_estimate; ++k, ++i) {  // the latest estimate with a random heading
    x_[i] = estimate_.pose.p.x() + 0.05 * rng_.normal();
    y_[i] = estimate_.pose.p.y() + 0.05 * rng_.normal();
    z_[i] = estimate_.pose.p.z() + 0.05 * rng_.normal();
    yaw_[i] = rng_.uniform(-M_PI, M_PI);
  }
  w_.assign(size_t(m), 1.0 / double(m));
  estimate_.particles = m;
  estimate_.injected = random + at_estimate;
}

namespace {

// The particle arrays, read-only.
struct ParticleView {
  const std::vector<double>&x, &y, &z, &yaw, &w;
  size_t size() const { return x.size(); }
  Vec3 p(size_t i) const { return Vec3(x[i], y[i], z[i]); }
};

// The centre of a cluster: weighted mean position and heading.
struct ClusterCentre {
  Vec3 mean;
  double yaw;
};

// The coarse (x, y, z) bin of side `r` holding the most weight, and its weighted mean.
ClusterCentre heaviest_bin(const ParticleView& P, double r) {
  std::vector<std::pair<uint64_t, uint32_t>> keyed(P.size());
  for (size_t i = 0; i < P.size(); ++i) {
    const auto q = [r](double v) { return uint64_t(int64_t(std::floor(v / r)) & 0x1FFFFF); };
    keyed[i] = {q(P.x[i]) | q(P.y[i]) << 21 | q(P.z[i]) << 42, uint32_t(i)};
  }
  std::sort(keyed.begin(), keyed.end());
  double best_w = -1.0;
  size_t best_begin = 0, best_end = 0;
  for (size_t a = 0; a < keyed.size();) {
    size_t b = a;
    double sum = 0.0;
    while (b < keyed.size() && keyed[b].first == keyed[a].first) sum += P.w[keyed[b++].second];
    if (sum > best_w) {
      best_w = sum;
      best_begin = a;
      best_end = b;
    }
    a = b;
  }
  Vec3 mean = Vec3::Zero();
  double sc = 0.0, ss = 0.0;
  for (size_t k = best_begin; k < best_end; ++k) {
    const size_t i = keyed[k].second;
    mean += P.w[i] * P.p(i);
    sc += P.w[i] * std::cos(P.yaw[i]);
    ss += P.w[i] * std::sin(P.yaw[i]);
  }
  mean /= best_w;
  return {mean, std::atan2(ss, sc)};
}

// Whether particle i lies near the centre `c`: position within `r`, heading within `yaw_r`.
inline bool near_centre(const ParticleView& P, size_t i, const ClusterCentre& c, double r,
                        double yaw_r) {
  return !((P.p(i) - c.mean).squaredNorm() > r * r ||
           std::abs(wrap_angle(P.yaw[i] - c.yaw)) > yaw_r);
}

// Two refinement passes over the neighbourhood of the centre `c`, which moves to the weighted
// mean of the particles near it; returns their weight (0 when none is near).
double refine_cluster(const ParticleView& P, ClusterCentre& c, double r, double yaw_r) {
  double cluster_w = 0.0;
  for (int pass = 0; pass < 2; ++pass) {
    Vec3 m = Vec3::Zero();
    double wsum = 0.0, cs = 0.0, sn = 0.0;
    for (size_t i = 0; i < P.size(); ++i) {
      if (!near_centre(P, i, c, r, yaw_r)) continue;
      m += P.w[i] * P.p(i);
      cs += P.w[i] * std::cos(P.yaw[i]);
      sn += P.w[i] * std::sin(P.yaw[i]);
      wsum += P.w[i];
    }
    if (wsum <= 0) break;
    c.mean = m / wsum;
    c.yaw = std::atan2(sn, cs);
    cluster_w = wsum;
  }
  return cluster_w;
}

// The cluster's weighted covariance over (x, y, z, yaw), plus the floors.
Eigen::Matrix4d cluster_covariance(const ParticleView& P, const ClusterCentre& c, double cluster_w,
                                   const MclParams& params) {
  const double r = params.cluster_radius_m;
  Eigen::Matrix4d cov = Eigen::Matrix4d::Zero();
  for (size_t i = 0; i < P.size() && cluster_w > 0; ++i) {
    if (!near_centre(P, i, c, r, params.cluster_yaw_rad)) continue;
    const Vec3 p = P.p(i);
    const Eigen::Vector4d d(p.x() - c.mean.x(), p.y() - c.mean.y(), p.z() - c.mean.z(),
                            wrap_angle(P.yaw[i] - c.yaw));
    cov += P.w[i] / cluster_w * d * d.transpose();
  }
  cov.diagonal() += Eigen::Vector4d(
      std::pow(params.covariance_floor_xy_m, 2), std::pow(params.covariance_floor_xy_m, 2),
      std::pow(params.covariance_floor_z_m, 2), std::pow(params.covariance_floor_yaw_rad, 2));
  return cov;
}

// A tight cluster: it holds converged_weight, and its largest standard deviation in the
// horizontal plane (eigenvalue of the 2 x 2 block) and its heading's are within the converged
// sigmas.
bool tight_cluster(const Eigen::Matrix4d& cov, double cluster_w, const MclParams& params) {
  const double a = cov(0, 0), b = cov(0, 1), d = cov(1, 1);
  const double sigma_xy = std::sqrt(0.5 * (a + d) + std::sqrt(0.25 * (a - d) * (a - d) + b * b));
  return cluster_w >= params.converged_weight && sigma_xy <= params.converged_sigma_xy_m &&
         std::sqrt(cov(3, 3)) <= params.converged_sigma_yaw_rad;
}

}  // namespace

void MonteCarloLocalizer::compute_estimate() {
  // Dominant cluster: the coarse (x, y, z) bin holding the most weight, then every particle near
  // that bin's weighted mean (position within cluster_radius_m, heading within cluster_yaw_rad).
  const ParticleView P{x_, y_, z_, yaw_, w_};
  ClusterCentre centre = heaviest_bin(P, params_.cluster_radius_m);
  const double cluster_w =
      refine_cluster(P, centre, params_.cluster_radius_m, params_.cluster_yaw_rad);
  MclEstimate& e = estimate_;
  e.pose = {centre.mean, centre.yaw};
  e.covariance = cluster_covariance(P, centre, cluster_w, params_);
  e.cluster_weight = cluster_w;
  e.particles = int(x_.size());
  // Status: converged = a tight cluster holding most weight whose observations stay as likely
  // as usual; lost = it was converged and is not any more (or the likelihood collapsed).
  const bool tight = tight_cluster(e.covariance, cluster_w, params_);
  const double ratio = e.w_slow > 0 ? e.w_fast / e.w_slow : 1.0;
  low_ratio_updates_ = ratio < params_.lost_ratio ? low_ratio_updates_ + 1 : 0;
  low_fit_updates_ = e.fit < params_.min_fit ? low_fit_updates_ + 1 : 0;
  const bool collapsed =
      low_ratio_updates_ >= params_.lost_updates || low_fit_updates_ >= params_.lost_updates;
  tight_updates_ = tight ? tight_updates_ + 1 : 0;
  if (tight && !collapsed && (was_converged_ || tight_updates_ >= params_.converged_updates)) {
    e.status = MclStatus::kConverged;
    was_converged_ = true;
    have_estimate_ = true;
  } else {
    e.status = was_converged_ ? MclStatus::kLost : MclStatus::kSearching;
  }
}

void MonteCarloLocalizer::mark_ambiguous() {
  was_converged_ = false;
  tight_updates_ = 0;
  if (estimate_.status == MclStatus::kConverged) estimate_.status = MclStatus::kAmbiguous;
}

void MonteCarloLocalizer::inject(const std::vector<Pose4>& poses, const Eigen::Vector4d& sigma,
                                 int per_pose) {
  require(sigma.allFinite() && (sigma.array() >= 0).all() && per_pose >= 0,
          "mcl: inject needs finite sigmas >= 0 and per_pose >= 0");
  for (const Pose4& pose : poses)
    require(pose.p.allFinite() && std::isfinite(pose.yaw), "mcl: inject needs finite poses");
  const size_t n = x_.size();
  if (poses.empty() || n == 0 || per_pose == 0) return;
  // At most half of the particles are replaced, spread evenly over the set.
  const size_t each = std::min(size_t(per_pose), n / (2 * poses.size()));
  if (each == 0) return;
  const size_t stride = n / (each * poses.size());
  size_t i = size_t(rng_.uniform() * double(stride)) % stride;
  double mean_w = 0.0;
  for (double w : w_) mean_w += w;
  mean_w /= double(n);
  for (const Pose4& pose : poses) {
    for (size_t k = 0; k < each; ++k, i += stride) {
      x_[i] = pose.p.x() + sigma[0] * rng_.normal();
      y_[i] = pose.p.y() + sigma[1] * rng_.normal();
      z_[i] = pose.p.z() + sigma[2] * rng_.normal();
      yaw_[i] = wrap_angle(pose.yaw + sigma[3] * rng_.normal());
      w_[i] = mean_w;
    }
  }
  double sum = 0.0;
  for (double w : w_) sum += w;
  for (double& w : w_) w /= sum;
  estimate_.injected += int(each * poses.size());
}

Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> MonteCarloLocalizer::particles() const {
  Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> out(Eigen::Index(x_.size()), 5);
  for (size_t i = 0; i < x_.size(); ++i)
    out.row(Eigen::Index(i)) << x_[i], y_[i], z_[i], yaw_[i], w_[i];
  return out;
}

void MonteCarloLocalizer::set_particles(
    const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor>>& rows) {
  require(rows.rows() > 0, "mcl: set_particles needs at least one row");
  require_finite(rows, "particles");
  require((rows.col(4).array() >= 0).all() && rows.col(4).sum() > 0,
          "mcl: particle weights must be >= 0, not all 0");
  const size_t n = size_t(rows.rows());
  x_.resize(n);
  y_.resize(n);
  z_.resize(n);
  yaw_.resize(n);
  w_.resize(n);
  const double sum = rows.col(4).sum();
  for (size_t i = 0; i < n; ++i) {
    x_[i] = rows(Eigen::Index(i), 0);
    y_[i] = rows(Eigen::Index(i), 1);
    z_[i] = rows(Eigen::Index(i), 2);
    yaw_[i] = wrap_angle(rows(Eigen::Index(i), 3));
    w_[i] = rows(Eigen::Index(i), 4) / sum;
  }
  if (estimate_.status == MclStatus::kUninitialized) estimate_.status = MclStatus::kSearching;
  estimate_.particles = int(n);  // the estimate itself follows at the next update
}

}  // namespace dronument
