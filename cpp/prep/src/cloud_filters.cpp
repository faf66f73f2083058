// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/prep/cloud_filters.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

#include <nanoflann.hpp>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

constexpr int kKeyBits = 18;  // per axis: +-2^17 voxels
constexpr int64_t kKeyHalf = int64_t{1} << (kKeyBits - 1);

// 64-bit key of (label, voxel): 10 bits of label above 3 x 18 bits of voxel coordinates.
uint64_t voxel_key(const Vec3& p, double inv_voxel, uint32_t label) {
  uint64_t key = uint64_t(label) << (3 * kKeyBits);
  for (int a = 0; a < 3; ++a) {
    const int64_t v = static_cast<int64_t>(std::floor(p[a] * inv_voxel)) + kKeyHalf;
    key |= uint64_t(v) << ((2 - a) * kKeyBits);
  }
  return key;
}

void check_cloud(const PointsRef& p, double voxel_m, const std::string& what) {
  require(p.rows() > 0, what + ": the cloud is empty");
  require_finite(p, "points");
  require_positive(voxel_m, "voxel size");
  const double limit = double(kKeyHalf - 1) * voxel_m;
  require(p.cwiseAbs().maxCoeff() < limit,
          what + ": coordinates exceed +-" + std::to_string(limit) + " m for a voxel of " +
              std::to_string(voxel_m) + " m; shift the cloud to a local origin first");
}

// Sorts point indices by key and calls visit(first, last) for each run of equal keys.
template <typename Visit>
void for_each_voxel(const std::vector<uint64_t>& keys, Visit&& visit) {
  std::vector<uint32_t> order(keys.size());
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return keys[a] < keys[b]; });
  for (size_t i = 0; i < order.size();) {
    size_t j = i + 1;
    while (j < order.size() && keys[order[j]] == keys[order[i]]) ++j;
    visit(order.data() + i, order.data() + j);
    i = j;
  }
}

struct CloudAdaptor {
  const PointsRef& p;
  size_t kdtree_get_point_count() const { return size_t(p.rows()); }
  double kdtree_get_pt(size_t i, size_t dim) const { return p(Eigen::Index(i), Eigen::Index(dim)); }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};
using KdTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, CloudAdaptor>,
                                        CloudAdaptor, 3, uint32_t>;

}  // namespace

LabelledPoints voxel_average(const PointsRef& p, const Eigen::Ref<const IndexVector>& labels,
                             double voxel_m) {
  check_cloud(p, voxel_m, "voxel_average");
  require(labels.size() == p.rows(), "labels must hold one entry per point");
  require(labels.size() == 0 || (labels.minCoeff() >= 0 && labels.maxCoeff() < 1024),
          "labels (station indices) must lie in [0, 1023]");
  std::vector<uint64_t> keys(size_t(p.rows()));
  const double inv = 1.0 / voxel_m;
  for (Eigen::Index i = 0; i < p.rows(); ++i)
    keys[i] = voxel_key(p.row(i).transpose(), inv, uint32_t(labels[i]));
  std::vector<Vec3> points;
  std::vector<int32_t> out_labels;
  for_each_voxel(keys, [&](const uint32_t* first, const uint32_t* last) {
    Vec3 sum = Vec3::Zero();
    for (const uint32_t* i = first; i != last; ++i) sum += p.row(*i).transpose();
    points.push_back(sum / double(last - first));
    out_labels.push_back(labels[*first]);
  });
  LabelledPoints out;
  out.points.resize(Eigen::Index(points.size()), 3);
  out.labels.resize(Eigen::Index(points.size()));
  for (size_t i = 0; i < points.size(); ++i) {
    out.points.row(Eigen::Index(i)) = points[i].transpose();
    out.labels[Eigen::Index(i)] = out_labels[i];
  }
  return out;
}

Neighbours nearest_neighbours(const PointsRef& p, int k) {
  require(k >= 2, "the neighbourhood needs k >= 2");
  require(p.rows() >= k, "the cloud has fewer points (" + std::to_string(p.rows()) +
                             ") than k = " + std::to_string(k));
  require_finite(p, "points");
  const CloudAdaptor cloud{p};
  KdTree tree(3, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  tree.buildIndex();
  Neighbours nn;
  nn.index.resize(p.rows(), k);
  nn.distance_m.resize(p.rows(), k);
  std::vector<uint32_t> index(static_cast<size_t>(k));
  std::vector<double> dist_sq(static_cast<size_t>(k));
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    const double query[3] = {p(i, 0), p(i, 1), p(i, 2)};
    const size_t found = tree.knnSearch(query, size_t(k), index.data(), dist_sq.data());
    for (int j = 0; j < k; ++j) {
      const size_t src = std::min(size_t(j), found - 1);
      nn.index(i, j) = index[src];
      nn.distance_m(i, j) = float(std::sqrt(dist_sq[src]));
    }
  }
  return nn;
}

Points median_filter(const PointsRef& p, const Neighbours& nn) {
  require(nn.index.rows() == p.rows(), "the neighbourhoods do not belong to this cloud");
  const Eigen::Index k = nn.index.cols();
  Points out(p.rows(), 3);
  std::vector<double> values(static_cast<size_t>(k));
  for (Eigen::Index i = 0; i < p.rows(); ++i) {
    for (int a = 0; a < 3; ++a) {
      for (Eigen::Index j = 0; j < k; ++j) values[size_t(j)] = p(nn.index(i, j), a);
      std::nth_element(values.begin(), values.begin() + k / 2, values.end());
      out(i, a) = values[size_t(k / 2)];
    }
  }
  return out;
}

MaskVector statistical_inliers(const Neighbours& nn, double std_ratio) {
  require(std_ratio > 0.0, "std_ratio must be positive");
  const Eigen::Index n = nn.distance_m.rows(), k = nn.distance_m.cols();
  require(n > 0 && k >= 2, "statistical_inliers needs neighbourhoods of at least two points");
  Eigen::VectorXd mean_distance(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    mean_distance[i] =
        nn.distance_m.row(i).tail(k - 1).cast<double>().mean();  // without the point itself
  }
  const double mu = mean_distance.mean();
  const double sigma = std::sqrt((mean_distance.array() - mu).square().mean());
  const double limit = mu + std_ratio * sigma;
  return (mean_distance.array() <= limit).matrix();
}

IndexVector uniform_sample(const PointsRef& p, double voxel_m) {
  check_cloud(p, voxel_m, "uniform_sample");
  std::vector<uint64_t> keys(size_t(p.rows()));
  const double inv = 1.0 / voxel_m;
  for (Eigen::Index i = 0; i < p.rows(); ++i) keys[i] = voxel_key(p.row(i).transpose(), inv, 0);
  std::vector<int32_t> kept;
  for_each_voxel(keys, [&](const uint32_t* first, const uint32_t* last) {
    const Vec3 center =
        ((p.row(*first).transpose() * inv).array().floor() + 0.5).matrix() * voxel_m;
    const uint32_t* best = std::min_element(first, last, [&](uint32_t a, uint32_t b) {
      return (p.row(a).transpose() - center).squaredNorm() <
             (p.row(b).transpose() - center).squaredNorm();
    });
    kept.push_back(int32_t(*best));
  });
  return Eigen::Map<const IndexVector>(kept.data(), Eigen::Index(kept.size()));
}

}  // namespace dronument
