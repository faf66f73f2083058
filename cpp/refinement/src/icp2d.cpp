// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/refinement/icp2d.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

#include "dronument/core/check.hpp"
#include "dronument/core/random.hpp"

namespace dronument {
namespace {

struct Pair {
  int ref, tgt;
  double d2;
  Vec2 src;  // the reference point at the pose of the association
};

Eigen::Matrix2d rot2(double yaw) {
  const double c = std::cos(yaw), s = std::sin(yaw);
  Eigen::Matrix2d R;
  R << c, -s, s, c;
  return R;
}

}  // namespace

IcpTarget::IcpTarget(std::vector<Vec2> points, double cell_m, double normal_radius_m,
                     double reach_m)
    : points_(std::move(points)), cell_m_(cell_m), inv_cell_(1.0 / cell_m) {
  require(cell_m > 0 && std::isfinite(cell_m) && normal_radius_m > 0 && reach_m > 0,
          "ICP target: cell_m, normal_radius_m and reach_m must be positive");
  for (const Vec2& p : points_) require(p.allFinite(), "ICP target: points must be finite");
  normals_.assign(points_.size(), Vec2::Zero());
  if (points_.empty()) return;
  grow_raster(reach_m);
  estimate_normals(normal_radius_m);
}

void IcpTarget::grow_raster(double reach_m) {
  Vec2 lo = points_[0], hi = points_[0];
  for (const Vec2& p : points_) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const int margin = int(std::ceil(reach_m * inv_cell_)) + 1;
  origin_ = lo - Vec2::Constant(margin * cell_m_);
  nx_ = int(std::floor((hi.x() - origin_.x()) * inv_cell_)) + margin + 1;
  ny_ = int(std::floor((hi.y() - origin_.y()) * inv_cell_)) + margin + 1;
  require(double(nx_) * double(ny_) < 1e8,
          "ICP target: the points span too large an area for the raster cell");
  nearest_.assign(size_t(nx_) * size_t(ny_), -1);
  std::vector<float> best(nearest_.size(), float(reach_m * reach_m));
  // Each point stamps the cells whose centres lie within reach, keeping per cell the point
  // nearest to its centre.
  const int r = margin - 1;
  const float cell2 = float(cell_m_ * cell_m_);
  for (size_t i = 0; i < points_.size(); ++i) {
    const Vec2 q =
        (points_[i] - origin_) * inv_cell_ - Vec2::Constant(0.5);  // in cell-centre units
    const int cx = int(q.x() + 0.5),
              cy = int(q.y() + 0.5);  // q >= margin - 0.5 > 0: truncation rounds
    const float fx = float(q.x()), fy = float(q.y());
    for (int y = cy - r; y <= cy + r; ++y) {
      const float dy = float(y) - fy, dy2 = dy * dy * cell2;
      float* row_best = &best[size_t(y) * size_t(nx_)];
      int32_t* row_near = &nearest_[size_t(y) * size_t(nx_)];
      for (int x = cx - r; x <= cx + r; ++x) {
        const float dx = float(x) - fx;
        const float d = dx * dx * cell2 + dy2;
        if (d < row_best[x]) {
          row_best[x] = d;
          row_near[x] = int32_t(i);
        }
      }
    }
  }
}

void IcpTarget::estimate_normals(double radius_m) {
  // Neighbours by a uniform grid of pitch radius_m (compressed rows).
  const double inv = 1.0 / radius_m;
  const int gx = int(std::floor((nx_ * cell_m_) * inv)) + 1,
            gy = int(std::floor((ny_ * cell_m_) * inv)) + 1;
  std::vector<int32_t> start(size_t(gx) * size_t(gy) + 1, 0), order(points_.size()),
      cell(points_.size());
  for (size_t i = 0; i < points_.size(); ++i) {
    const int x = std::min(gx - 1, int((points_[i].x() - origin_.x()) * inv));
    const int y = std::min(gy - 1, int((points_[i].y() - origin_.y()) * inv));
    cell[i] = y * gx + x;
    ++start[size_t(cell[i]) + 1];
  }
  for (size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
  std::vector<int32_t> fill(start.begin(), start.end() - 1);
  for (size_t i = 0; i < points_.size(); ++i) order[size_t(fill[size_t(cell[i])]++)] = int32_t(i);
  const double r2 = radius_m * radius_m;
  for (size_t i = 0; i < points_.size(); ++i) {
    const Vec2& p = points_[i];
    const int cx = cell[i] % gx, cy = cell[i] / gx;
    Vec2 mean = Vec2::Zero();
    Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
    int n = 0;
    for (int y = std::max(0, cy - 1); y <= std::min(gy - 1, cy + 1); ++y) {
      for (int x = std::max(0, cx - 1); x <= std::min(gx - 1, cx + 1); ++x) {
        const size_t c = size_t(y) * size_t(gx) + size_t(x);
        for (int32_t k = start[c]; k < start[c + 1]; ++k) {
          const Vec2 d = points_[size_t(order[size_t(k)])] - p;
          if (d.squaredNorm() > r2) continue;
          mean += d;
          S += d * d.transpose();
          ++n;
        }
      }
    }
    if (n < 3) continue;
    mean /= n;
    S = S / n - mean * mean.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(S);
    const Eigen::Vector2d ev = eig.eigenvalues();
    if (ev[1] <= 0.0 || ev[0] > 0.25 * ev[1]) continue;  // a blob, not a line
    normals_[i] = eig.eigenvectors().col(0).normalized();
  }
}

std::vector<Vec2> project_dedup(const std::vector<Eigen::Vector3d>& points, double cell_m) {
  require(cell_m > 0, "projection: cell_m must be positive");
  std::vector<std::pair<int64_t, int32_t>> keyed;
  keyed.reserve(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const int64_t ix = int64_t(std::floor(points[i].x() / cell_m)),
                  iy = int64_t(std::floor(points[i].y() / cell_m));
    keyed.emplace_back(int64_t((uint64_t(ix) << 32) ^ (uint64_t(iy) & 0xffffffffu)), int32_t(i));
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<Vec2> out;
  for (size_t a = 0; a < keyed.size();) {
    size_t b = a;
    Vec2 sum = Vec2::Zero();
    for (; b < keyed.size() && keyed[b].first == keyed[a].first; ++b)
      sum += points[size_t(keyed[b].second)].head<2>();
    out.push_back(sum / double(b - a));
    a = b;
  }
  return out;
}

Eigen::Matrix3d icp_covariance(const std::vector<Vec2>& reference, const IcpTarget& target,
                               const Pose2& pose, const std::vector<std::pair<int, int>>& pairs,
                               const IcpParams& params, const std::vector<double>* weights) {
  const Eigen::Matrix2d R = rot2(pose.z());
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  double sum_r2 = 0.0, sum_w = 0.0;
  int n = 0;
  for (const auto& [i, j] : pairs) {
    const Vec2& nrm = target.normals()[size_t(j)];
    if (nrm.squaredNorm() == 0.0) continue;
    const Vec2 rp = R * reference[size_t(i)];
    const Vec2 s = rp + pose.head<2>();
    const double r = nrm.dot(s - target.points()[size_t(j)]);
    const Eigen::Vector3d J(nrm.x(), nrm.y(), nrm.dot(Vec2(-rp.y(), rp.x())));
    const double w = weights ? (*weights)[size_t(i)] : 1.0;
    H += w * J * J.transpose();
    sum_r2 += w * r * r;
    sum_w += w;
    ++n;
  }
  Eigen::Matrix3d floor =
      Eigen::Vector3d(params.covariance_floor_xy_m * params.covariance_floor_xy_m,
                      params.covariance_floor_xy_m * params.covariance_floor_xy_m,
                      params.covariance_floor_yaw_rad * params.covariance_floor_yaw_rad)
          .asDiagonal();
  if (n <= 3) return Eigen::Matrix3d::Identity() * 1e2 + floor;
  // Residual variance per unit weight (the reduced chi-square when weights are 1 / sigma^2).
  // (Scale-free: weights scaled by c scale both this and H by c.)
  const double sigma2 = std::max(sum_r2 / double(n - 3), 1e-12 * sum_w / double(n));
  // A direction no pair constrains (a long corridor) keeps a large variance instead of infinity.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(H);
  Eigen::Vector3d inv = eig.eigenvalues();
  for (int k = 0; k < 3; ++k) inv[k] = inv[k] > 1e-9 ? 1.0 / inv[k] : 1e9;
  Eigen::Matrix3d C = eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
  C *= sigma2 * params.covariance_inflation;
  for (int k = 0; k < 3; ++k) C(k, k) = std::min(C(k, k), 1e4);
  return C + floor;
}

namespace {

void check_icp_inputs(const std::vector<Vec2>& reference, const Pose2& guess,
                      const IcpParams& params, const std::vector<double>* weights) {
  require(
      params.max_iterations >= 1 && params.max_correspondence_m > 0 && params.median_factor > 0 &&
          params.ransac_iterations >= 1 && params.ransac_sample >= 2 &&
          params.ransac_threshold_m > 0 && params.min_correspondences >= 3 &&
          params.covariance_inflation > 0 && params.point_to_line_steps >= 0 &&
          params.degenerate_ratio >= 0,
      "ICP settings: need max_iterations >= 1, positive distances and factors, ransac_sample >= 2, "
      "min_correspondences >= 3");
  require(guess.allFinite(), "ICP: the initial guess must be finite");
  require(!weights || weights->size() == reference.size(), "ICP: one weight per reference point");
  if (weights) {
    for (double w : *weights)
      require(std::isfinite(w) && w > 0, "ICP: weights must be finite and positive");
  }
}

// A rigid correction of the RANSAC rejector and the number of probe pairs that agree with it.
struct Hypothesis {
  int count = -1;
  double yaw = 0.0;
  Vec2 t = Vec2::Zero();
};

// Whether pair `c` agrees with the rigid correction (R, t) to within sqrt(thr2).
inline bool agrees(const Eigen::Matrix2d& R, const Vec2& t, const Pair& c, const IcpTarget& target,
                   double thr2) {
  return (R * c.src + t - target.points()[size_t(c.tgt)]).squaredNorm() <= thr2;
}

// RANSAC: the rigid correction, from two pairs at a time, that most of a fixed random probe of
// the pairs agrees with.
Hypothesis best_hypothesis(const std::vector<Pair>& pairs, const IcpTarget& target,
                           const IcpParams& params) {
  Rng rng(params.seed);  // the same hypotheses at each call
  const int m = int(pairs.size());
  const int sample = std::min(m, params.ransac_sample);
  std::vector<int> probe(static_cast<size_t>(sample));
  for (int k = 0; k < sample; ++k) probe[size_t(k)] = sample == m ? k : int(rng.uniform() * m) % m;
  const double thr2 = params.ransac_threshold_m * params.ransac_threshold_m;
  Hypothesis best;
  for (int it = 0; it < params.ransac_iterations; ++it) {
    const Pair& p = pairs[size_t(int(rng.uniform() * m) % m)];
    const Pair& q = pairs[size_t(int(rng.uniform() * m) % m)];
    const Vec2 sa = p.src, sb = q.src, ta = target.points()[size_t(p.tgt)],
               tb = target.points()[size_t(q.tgt)];
    const Vec2 u = sb - sa, v = tb - ta;
    if (u.squaredNorm() < 0.25) continue;  // too close together to fix a rotation
    const double yaw = std::atan2(u.x() * v.y() - u.y() * v.x(), u.dot(v));
    const Eigen::Matrix2d Rh = rot2(yaw);
    const Vec2 t = ta - Rh * sa;
    int count = 0;
    for (int k : probe) count += agrees(Rh, t, pairs[size_t(k)], target, thr2);
    if (count > best.count) best = {count, yaw, t};
  }
  return best;
}

// The correspondences of the ICP and their rejectors, with working buffers kept across
// iterations.
class Associator {
 public:
  Associator(const std::vector<Vec2>& reference, const IcpTarget& target, const IcpParams& params)
      : reference_(reference), target_(target), params_(params), owner_(target.size(), -1) {}

  // Pairs at `pose`: nearest target points, then the median rejector, optionally the duplicate
  // rejector and the RANSAC rejector.
  const std::vector<Pair>& associate(const Pose2& pose, bool with_ransac, bool with_one_to_one) {
    nearest_pairs(pose);
    if (!pairs_.empty()) reject_far_from_median();
    if (with_one_to_one) reject_duplicates();
    if (with_ransac && int(pairs_.size()) >= params_.min_correspondences) reject_by_ransac();
    return pairs_;
  }

 private:
  void nearest_pairs(const Pose2& pose) {
    const Eigen::Matrix2d R = rot2(pose.z());
    pairs_.clear();
    for (size_t i = 0; i < reference_.size(); ++i) {
      double d2 = 0.0;
      const Vec2 src = R * reference_[i] + pose.head<2>();
      const int j = target_.nearest(src, params_.max_correspondence_m, d2);
      if (j >= 0) pairs_.push_back({int(i), j, d2, src});
    }
  }

  // Median distance rejector.
  void reject_far_from_median() {
    dists_.resize(pairs_.size());
    for (size_t k = 0; k < pairs_.size(); ++k) dists_[k] = pairs_[k].d2;
    std::nth_element(dists_.begin(), dists_.begin() + dists_.size() / 2, dists_.end());
    const double med = std::sqrt(dists_[dists_.size() / 2]);
    const double lim = std::max(params_.median_factor * med, params_.median_floor_m);
    pairs_.erase(std::remove_if(pairs_.begin(), pairs_.end(),
                                [&](const Pair& p) { return p.d2 > lim * lim; }),
                 pairs_.end());
  }

  // Duplicate rejector: each target point keeps its closest reference point.
  void reject_duplicates() {
    kept_.clear();
    for (const Pair& p : pairs_) {
      int32_t& o = owner_[size_t(p.tgt)];
      if (o < 0) {
        o = int32_t(kept_.size());
        kept_.push_back(p);
      } else if (p.d2 < kept_[size_t(o)].d2) {
        kept_[size_t(o)] = p;
      }
    }
    for (const Pair& p : kept_) owner_[size_t(p.tgt)] = -1;
    pairs_.swap(kept_);
  }

  // RANSAC rejector: the pairs that agree with the best rigid correction, if enough do.
  void reject_by_ransac() {
    const Hypothesis best = best_hypothesis(pairs_, target_, params_);
    if (best.count <= 0) return;
    const Eigen::Matrix2d Rh = rot2(best.yaw);
    const double thr2 = params_.ransac_threshold_m * params_.ransac_threshold_m;
    kept_.clear();
    for (const Pair& c : pairs_) {
      if (agrees(Rh, best.t, c, target_, thr2)) kept_.push_back(c);
    }
    if (int(kept_.size()) >= params_.min_correspondences) pairs_.swap(kept_);
  }

  const std::vector<Vec2>& reference_;
  const IcpTarget& target_;
  const IcpParams& params_;
  std::vector<Pair> pairs_, kept_;
  std::vector<int32_t> owner_;  // one-to-one: index into kept_ of a target point's pair
  std::vector<double> dists_;
};

// Weighted Procrustes in one pass over the pairs (centred sums from raw ones): the rigid
// correction (dyaw, dt) that best maps the pairs' reference points onto their target points.
// False when the pairs carry no weight.
bool procrustes(const std::vector<Pair>& pairs, const IcpTarget& target, const IcpParams& params,
                const std::vector<double>* weights, double& dyaw, Vec2& dt) {
  const double k2 = params.kernel_m * params.kernel_m;
  double sw = 0.0, sx = 0.0, sd = 0.0;
  Vec2 sa = Vec2::Zero(), sb = Vec2::Zero();
  for (const Pair& pr : pairs) {
    const double wk = (params.kernel_m > 0 ? 1.0 / (1.0 + pr.d2 / k2) : 1.0) *
                      (weights ? (*weights)[size_t(pr.ref)] : 1.0);
    const Vec2& av = pr.src;
    const Vec2& bv = target.points()[size_t(pr.tgt)];
    sw += wk;
    sa += wk * av;
    sb += wk * bv;
    sx += wk * (av.x() * bv.y() - av.y() * bv.x());
    sd += wk * av.dot(bv);
  }
  if (!(sw > 0.0)) return false;
  const Vec2 ca = sa / sw, cb = sb / sw;
  const double cross = sx - sw * (ca.x() * cb.y() - ca.y() * cb.x());
  const double dot = sd - sw * ca.dot(cb);
  dyaw = std::atan2(cross, dot);
  dt = cb - rot2(dyaw) * ca;
  return true;
}

// pose <- (dyaw, dt) o pose. True when the step is below the epsilons: it is judged by how far
// the pose itself moved (dt alone also holds the turn's lever about the map origin).
bool step_converged(Pose2& pose, double dyaw, const Vec2& dt, const IcpParams& params) {
  const Vec2 before = pose.head<2>();
  pose.head<2>() = rot2(dyaw) * pose.head<2>() + dt;
  pose.z() = std::remainder(pose.z() + dyaw, 2.0 * M_PI);
  return (pose.head<2>() - before).norm() < params.translation_epsilon_m &&
         std::abs(dyaw) < params.rotation_epsilon_rad;
}

// One Gauss-Newton step of the weighted point-to-line cost sum w (n^T (T p - q))^2 over `pairs`
// (Censi 2008, PL-ICP), solved in the directions the pairs constrain (Zhang et al. 2016: a
// degenerate direction is not updated). True when the step is below the epsilons.
bool point_to_line_step(const std::vector<Pair>& pairs, const std::vector<Vec2>& reference,
                        const IcpTarget& target, const IcpParams& params,
                        const std::vector<double>* weights, Pose2& pose) {
  const Eigen::Matrix2d R = rot2(pose.z());
  const double k2 = params.kernel_m * params.kernel_m;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  int n = 0;
  for (const Pair& pr : pairs) {
    const Vec2& nrm = target.normals()[size_t(pr.tgt)];
    if (nrm.squaredNorm() == 0.0) continue;
    const Vec2 rp = R * reference[size_t(pr.ref)];
    const double r = nrm.dot(rp + pose.head<2>() - target.points()[size_t(pr.tgt)]);
    const Eigen::Vector3d J(nrm.x(), nrm.y(), nrm.dot(Vec2(-rp.y(), rp.x())));
    const double w = (params.kernel_m > 0 ? 1.0 / (1.0 + r * r / k2) : 1.0) *
                     (weights ? (*weights)[size_t(pr.ref)] : 1.0);
    H += w * J * J.transpose();
    g += w * r * J;
    ++n;
  }
  if (n < params.min_correspondences) return true;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(H);
  const Eigen::Vector3d ev = eig.eigenvalues();
  if (!(ev[2] > 0.0)) return true;
  Eigen::Vector3d step = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) {
    if (ev[k] <= params.degenerate_ratio * ev[2]) continue;
    const Eigen::Vector3d v = eig.eigenvectors().col(k);
    step -= (v.dot(g) / ev[k]) * v;
  }
  // A step beyond the pairing distance leaves the pairs it was computed from: stop there.
  if (!step.allFinite() || step.head<2>().norm() > params.max_correspondence_m) return true;
  pose.head<2>() += step.head<2>();
  pose.z() = std::remainder(pose.z() + step.z(), 2.0 * M_PI);
  return step.head<2>().norm() < params.translation_epsilon_m &&
         std::abs(step.z()) < params.rotation_epsilon_rad;
}

// The final pairs at the solution `pose` (all rejectors): the error, the inlier share and the
// covariance.
void finish(const std::vector<Pair>& pairs, const std::vector<Vec2>& reference,
            const IcpTarget& target, const Pose2& pose, const IcpParams& params,
            const std::vector<double>* weights, IcpResult& res) {
  res.pose = pose;
  res.correspondences = int(pairs.size());
  res.inlier_share = double(pairs.size()) / double(reference.size());
  if (int(pairs.size()) < params.min_correspondences) {
    res.status = IcpStatus::kTooFewCorrespondences;
    return;
  }
  double sum = 0.0;
  std::vector<std::pair<int, int>> ij;
  ij.reserve(pairs.size());
  for (const Pair& p : pairs) {
    sum += p.d2;
    ij.emplace_back(p.ref, p.tgt);
  }
  res.eps_m2 = sum / double(pairs.size());
  res.covariance = icp_covariance(reference, target, pose, ij, params, weights);
  if (res.inlier_share < params.min_inlier_share && res.status == IcpStatus::kOk) {
    res.status = IcpStatus::kTooFewCorrespondences;
  }
}

}  // namespace

IcpResult icp2d(const std::vector<Vec2>& reference, const IcpTarget& target, const Pose2& guess,
                const IcpParams& params, const std::vector<double>* weights) {
  check_icp_inputs(reference, guess, params, weights);
  IcpResult res;
  res.pose = guess;
  if (int(reference.size()) < params.min_correspondences || target.size() < 3) return res;
  Associator associator(reference, target, params);
  Pose2 pose = guess;
  res.status = IcpStatus::kNotConverged;
  for (int it = 0; it < params.max_iterations; ++it) {
    // RANSAC removes gross outliers where the guess is least certain (the first association)
    // and in the final pairs; the duplicate rejector thins the final pairs (applied at every
    // iteration it slows convergence: the pairs it keeps are those already aligned); the
    // median rejector acts at every iteration.
    const std::vector<Pair>& pairs = associator.associate(pose, params.ransac && it == 0, false);
    res.iterations = it + 1;
    double dyaw = 0.0;
    Vec2 dt = Vec2::Zero();
    if (int(pairs.size()) < params.min_correspondences ||
        !procrustes(pairs, target, params, weights, dyaw, dt)) {
      res.status = IcpStatus::kTooFewCorrespondences;
      break;
    }
    if (step_converged(pose, dyaw, dt, params)) {
      res.status = IcpStatus::kOk;
      break;
    }
  }
  if (res.status == IcpStatus::kTooFewCorrespondences) return res;
  for (int step = 0; step < params.point_to_line_steps; ++step) {
    const std::vector<Pair>& pairs = associator.associate(pose, false, params.one_to_one);
    if (point_to_line_step(pairs, reference, target, params, weights, pose)) break;
  }
  finish(associator.associate(pose, params.ransac, params.one_to_one), reference, target, pose,
         params, weights, res);
  return res;
}

}  // namespace dronument
