// SPDX-License-Identifier: BSD-3-Clause
// Monte Carlo localization in 4 DoF (x, y, z, yaw) in a 3-D map (paper, "Monte Carlo
// Localization"): odometry motion model, likelihood-field or beam observation model, KLD
// sampling, Augmented MCL injection, low-variance resampling, dominant-cluster estimate.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>

#include "dronument/core/pose.hpp"
#include "dronument/core/random.hpp"
#include "dronument/mcl/beams.hpp"
#include "dronument/mcl/likelihood_field.hpp"

namespace dronument {

/// Odometry motion model noise (1-sigma): proportional to the motion plus a random walk in time.
struct MotionNoise {
  double xy_per_m = 0.10;        ///< m per m travelled
  double yaw_per_rad = 0.10;     ///< rad per rad turned
  double yaw_per_m = 0.03;       ///< rad per m travelled
  double z_per_m = 0.05;         ///< m per m travelled
  double xy_per_sqrt_s = 0.20;   ///< m/sqrt(s): dead-reckoning drift while hovering
  double z_per_sqrt_s = 0.30;    ///< m/sqrt(s): the rangefinders, not the IMUs, hold the height
  double yaw_per_sqrt_s = 0.02;  ///< rad/sqrt(s)
};

enum class ObservationModel { kLikelihoodField, kBeamFast, kBeamOctomap };

/// Beam model (Thrun et al., "Probabilistic Robotics", ch. 6): mixture of a Gaussian around the
/// ray-cast range, short readings, max-range readings and uniform noise.
struct BeamModelParams {
  double sigma_hit_m = 0.15;
  double z_hit = 0.8, z_short = 0.05, z_max = 0.05, z_rand = 0.1;
  double lambda_short = 0.5;  ///< 1/m
};

/// kAmbiguous: the particles formed a tight cluster, but another pose explains the recent scans
/// about as well or better (a self-similar building); the competing poses are kept as
/// hypotheses and the search goes on.
enum class MclStatus : int {
  kUninitialized = 0,
  kSearching = 1,
  kConverged = 2,
  kLost = 3,
  kAmbiguous = 4
};

/// The most particles any setting may ask for (min, max, search and global counts, an initial
/// pose's cloud): a larger count is refused with a std::invalid_argument naming it.
constexpr int kMaxParticles = 2'000'000;

struct MclParams {
  // KLD sampling (Fox 2001, 2003): bins and bound.
  int min_particles = 300;
  int max_particles = 100000;
  int search_min_particles = 5000;  ///< lower bound while not converged: rival modes keep particles
  double kld_epsilon = 0.05;
  double kld_z = 2.326;  ///< upper 1 - delta quantile of N(0, 1); delta = 0.01
  double bin_xy_m = 0.5, bin_z_m = 0.5, bin_yaw_rad = 0.1745;
  // Augmented MCL.
  double alpha_slow = 0.002, alpha_fast = 0.1;
  int static_injection = 40;   ///< particles at the estimate with random heading, per resampling
  double injection_cap = 0.5;  ///< at most this fraction of the particles is injected at once
  // Observation.
  ObservationModel model = ObservationModel::kLikelihoodField;
  FieldParams field;
  BeamModelParams beam;
  double beam_max_range_m = 25.0;  ///< the beam models' ray-cast range (readings are clamped here)
  double likelihood_exponent = 0.5;  ///< tempering: beams are not independent
  /// Adaptive tempering: the exponent is lowered (never raised above likelihood_exponent) so
  /// that one update keeps an effective sample size of at least this share of the particles;
  /// a global search then narrows over several updates instead of collapsing on the first.
  double min_ess_share = 0.2;
  /// Exponent while not converged: consecutive scans of a hovering vehicle repeat much of the
  /// same evidence, so a global search takes it in slowly and lets rival modes compete.
  double search_exponent = 0.1;
  /// The likelihood field's width follows the dominant cluster's spread, between
  /// FieldParams::sigma_hit_m (tracking) and this (a global search), so that a sparse cloud
  /// of particles is not emptied by a likelihood narrower than its spacing.
  double sigma_search_m = 0.6;
  double resample_threshold =
      0.5;  ///< resample when the effective sample size falls below this share
  MotionNoise motion;
  // Free-space sampling (global initialization and injection).
  double clearance_m = 0.25;
  double min_height_m = 0.2, max_height_m = 12.0;
  double range_proposal_sigma_m = 0.1;  ///< z from the down rangefinder when it is valid
  // Estimate and status.
  double cluster_radius_m = 1.0, cluster_yaw_rad = 0.5;
  double converged_sigma_xy_m = 0.3, converged_sigma_yaw_rad = 0.1, converged_weight = 0.7;
  int converged_updates = 10;  ///< the tight-cluster test must hold this many updates in a row
  /// Posterior mean per-beam likelihood below this: the scan does not fit the map where the
  /// particles are (a wrong pose, or a map that lacks what the sensors see); not converged.
  double min_fit = 0.2;
  double lost_ratio = 0.2;  ///< w_fast / w_slow below this ...
  int lost_updates = 5;     ///< ... for this many updates in a row: lost
  double covariance_floor_xy_m = 0.02, covariance_floor_z_m = 0.02,
         covariance_floor_yaw_rad = 0.005;
};

/// The estimate after an update: weighted mean of the dominant cluster, its covariance over
/// (x, y, z, yaw), the share of weight it holds and the filter's status.
struct MclEstimate {
  Pose4 pose;
  Eigen::Matrix4d covariance = Eigen::Matrix4d::Identity();
  double cluster_weight = 0.0;
  MclStatus status = MclStatus::kUninitialized;
  int particles = 0;
  double w_slow = 0.0, w_fast = 0.0;
  int injected = 0;
  double exponent = 0.0;  ///< likelihood exponent the last update used (adaptive tempering)
  double fit = 1.0;       ///< posterior mean per-beam likelihood of the last update, in (0, 1]
};

class MonteCarloLocalizer {
 public:
  /// `map` must outlive the localizer (the beam models ray-cast in it).
  MonteCarloLocalizer(const OccupancyMap& map, const MclParams& params, uint64_t seed);

  /// Uniform over the flight space (heights as MclParams says); with a valid down range
  /// (`z_down_m`, distance below the body origin) z is drawn from it above the floor.
  void init_global(int particles, double z_down_m = std::numeric_limits<double>::quiet_NaN());
  /// Gaussian around `pose` with 1-sigma (x, y, z, yaw).
  void init_pose(const Pose4& pose, const Eigen::Vector4d& sigma, int particles);
  /// Motion update with the odometry increment `delta` (heading frame of the previous pose)
  /// over `dt_s`.
  void predict(const Pose4& delta, double dt_s);
  /// Measurement update with `beams`; then resampling (KLD, injection). `z_down_m` is used
  /// for the injected particles' heights. Throws std::invalid_argument for an empty beam set.
  const MclEstimate& update(const BeamSet& beams,
                            double z_down_m = std::numeric_limits<double>::quiet_NaN());

  /// The tight cluster is not to be trusted (another pose fits as well): the status becomes
  /// kAmbiguous and convergence must be earned again.
  void mark_ambiguous();
  /// Replaces `per_pose` particles for each of `poses` by draws around it (1-sigma x, y, z,
  /// yaw), at the mean weight: a proposal from outside the filter (a global scan match).
  void inject(const std::vector<Pose4>& poses, const Eigen::Vector4d& sigma, int per_pose);
  /// Voxel indices (of the likelihood field's grid) where the vehicle may be.
  const std::vector<uint32_t>& flight_space() const { return flight_space_; }

  /// Per-particle log-likelihood of `beams` (no state change): the observation model alone.
  std::vector<double> log_likelihoods(const BeamSet& beams) const;

  const MclEstimate& estimate() const { return estimate_; }
  int size() const { return int(x_.size()); }
  /// Particles as rows (x, y, z, yaw, weight).
  Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> particles() const;
  void set_particles(
      const Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor>>& rows);
  const LikelihoodField& field() const { return field_; }
  LikelihoodField& field() { return field_; }
  const MclParams& params() const { return params_; }
  /// KLD-sampling bound (Fox 2003): particles needed for `bins` occupied bins.
  static int kld_bound(int bins, double epsilon, double z);

 private:
  void weigh(const BeamSet& beams, std::vector<double>& log_w) const;
  double beam_log_likelihood(const BeamSet& beams, size_t particle) const;
  int count_bins(const std::vector<uint32_t>& pick) const;
  double tempering(const std::vector<double>& log_w, double top) const;
  void resample(const std::vector<double>& w, double z_down_m);
  void sample_free(size_t i, double z_down_m);
  void compute_estimate();

  const OccupancyMap& map_;
  MclParams params_;
  LikelihoodField field_;
  std::vector<uint32_t> flight_space_;
  Rng rng_;
  std::vector<double> x_, y_, z_, yaw_, w_;
  MclEstimate estimate_;
  bool have_estimate_ = false;
  int low_ratio_updates_ = 0;
  int tight_updates_ = 0;
  int low_fit_updates_ = 0;
  bool was_converged_ = false;
};

}  // namespace dronument
