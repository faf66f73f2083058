// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/planning/seen_space.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kMaxVoxels = 64e6;

// The index range [lo, hi] of the voxels (per axis) whose centres lie within `r` of `p`, in
// grid units relative to the min corner (a voxel's centre is at i + 0.5).
void centre_span(double p, double r, int& lo, int& hi) {
  lo = int(std::ceil(p - r - 0.5));
  hi = int(std::floor(p + r - 0.5));
}

}  // namespace

SeenSpace::SeenSpace(const Vec3& min_corner_m, int nx, int ny, int nz, double resolution_m,
                     double free_range_m, double clear_range_m, double min_range_m,
                     double obstacle_memory_s)
    : min_corner_m_(min_corner_m),
      dims_(nx, ny, nz),
      resolution_m_(resolution_m),
      free_range_m_(free_range_m),
      clear_range_m_(clear_range_m),
      min_range_m_(min_range_m),
      obstacle_memory_s_(obstacle_memory_s) {
  require(obstacle_memory_s > 0.0 && !std::isnan(obstacle_memory_s),
          "SeenSpace: obstacle_memory_s must be positive (inf: obstacles are kept)");
  require_finite(min_corner_m.transpose(), "SeenSpace: min_corner_m");
  require(std::isfinite(min_range_m) && min_range_m >= 0.0 && min_range_m < free_range_m,
          "SeenSpace: min_range_m must lie in [0, free_range_m)");
  require(nx > 0 && ny > 0 && nz > 0, [&] {
    return "SeenSpace: the shape must be positive, got (" + std::to_string(nx) + ", " +
           std::to_string(ny) + ", " + std::to_string(nz) + ")";
  });
  require(double(nx) * ny * nz <= kMaxVoxels, [&] {
    return "SeenSpace: " + std::to_string(double(nx) * ny * nz) +
           " voxels exceed the limit of 64e6; use a coarser resolution";
  });
  require_positive(resolution_m, "SeenSpace: resolution_m");
  require_positive(free_range_m, "SeenSpace: free_range_m");
  require(clear_range_m >= 0.0 && std::isfinite(clear_range_m),
          "SeenSpace: clear_range_m must be finite and >= 0");
  const size_t n = size_t(nx) * size_t(ny) * size_t(nz);
  states_.assign(n, uint8_t(SeenState::kUnknown));
  first_free_s_.assign(n, kInf);
}

void SeenSpace::set_free(size_t i, double t_s) {
  const SeenState s = SeenState(states_[i]);
  if (s == SeenState::kFree) return;
  if (s == SeenState::kOccupied) --occupied_count_;
  ++free_count_;
  states_[i] = uint8_t(SeenState::kFree);
  if (first_free_s_[i] == kInf) first_free_s_[i] = t_s;
}

void SeenSpace::set_occupied(size_t i, double t_s) {
  if (std::isfinite(obstacle_memory_s_)) {
    last_hit_s_[i] = t_s;
    hit_queue_.emplace_back(i, t_s);
  }
  const SeenState s = SeenState(states_[i]);
  if (s == SeenState::kOccupied) return;
  if (s == SeenState::kFree) --free_count_;
  ++occupied_count_;
  states_[i] = uint8_t(SeenState::kOccupied);
}

void SeenSpace::forget(double t_s) {
  while (!hit_queue_.empty() && hit_queue_.front().second < t_s - obstacle_memory_s_) {
    const size_t i = hit_queue_.front().first;
    hit_queue_.pop_front();
    const auto it = last_hit_s_.find(i);
    if (it == last_hit_s_.end() || it->second >= t_s - obstacle_memory_s_) continue;  // hit since
    last_hit_s_.erase(it);
    if (SeenState(states_[i]) != SeenState::kOccupied) continue;  // cleared by a near ray
    --occupied_count_;
    states_[i] = uint8_t(SeenState::kUnknown);
  }
}

// Amanatides & Woo 1987: per axis the parameter of the next voxel boundary (t_max) and the
// parameter per voxel (t_delta); step along the axis whose boundary comes first. The ray is
// first clipped to the grid's box (slab test).
template <typename Visit>
void SeenSpace::walk(const Vec3& origin_m, const Vec3& direction, double length_m,
                     Visit&& visit) const {
  const Vec3 o = (origin_m - min_corner_m_) / resolution_m_;  // grid units
  const Vec3 d = direction / resolution_m_;                   // grid units per metre
  double t0 = 0.0, t1 = length_m;
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0.0) {
      if (o[a] < 0.0 || o[a] >= dims_[a]) return;
      continue;
    }
    double ta = -o[a] / d[a], tb = (dims_[a] - o[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (!(t0 < t1)) return;
  Vec3i c, step;
  Vec3 t_max, t_delta;
  for (int a = 0; a < 3; ++a) {
    c[a] = std::clamp(int(std::floor(o[a] + t0 * d[a])), 0, dims_[a] - 1);
    step[a] = d[a] > 0.0 ? 1 : (d[a] < 0.0 ? -1 : 0);
    t_max[a] = step[a] != 0 ? (c[a] + (step[a] > 0) - o[a]) / d[a] : kInf;
    t_delta[a] = step[a] != 0 ? std::abs(1.0 / d[a]) : kInf;
  }
  double t = t0;
  while (true) {
    visit(index(c), t);
    int a = 0;
    if (t_max[1] < t_max[a]) a = 1;
    if (t_max[2] < t_max[a]) a = 2;
    t = t_max[a];
    if (t >= t1) return;
    c[a] += step[a];
    if (c[a] < 0 || c[a] >= dims_[a]) return;
    t_max[a] += t_delta[a];
  }
}

void SeenSpace::integrate(double t_s, const Vec3& origin_m, const PointsRef& directions,
                          const VecX& range_m, const std::vector<uint8_t>& supported,
                          const std::vector<uint8_t>& frees) {
  require(std::isfinite(t_s), "SeenSpace.integrate: t_s must be finite");
  require(t_s >= last_t_s_, [&] {
    return "SeenSpace.integrate: t_s (" + std::to_string(t_s) +
           ") is earlier than the previous frame's (" + std::to_string(last_t_s_) +
           "): time must not go backwards";
  });
  require_finite(origin_m.transpose(), "SeenSpace.integrate: origin_m");
  const Eigen::Index n = directions.rows();
  require(range_m.size() == n && Eigen::Index(supported.size()) == n, [&] {
    return "SeenSpace.integrate: directions has " + std::to_string(n) + " rows but range_m has " +
           std::to_string(range_m.size()) + " and supported " + std::to_string(supported.size());
  });
  require(frees.empty() || Eigen::Index(frees.size()) == n, [&] {
    return "SeenSpace.integrate: frees has " + std::to_string(frees.size()) + " entries for " +
           std::to_string(n) + " rays";
  });
  require_finite(directions, "SeenSpace.integrate: directions");
  for (Eigen::Index i = 0; i < n; ++i) {
    require(directions.row(i).squaredNorm() > 1e-24, [&] {
      return "SeenSpace.integrate: directions row " + std::to_string(i) + " is zero";
    });
    require(!(range_m[i] < 0.0),
            [&] { return "SeenSpace.integrate: range_m[" + std::to_string(i) + "] is negative"; });
  }
  last_t_s_ = t_s;
  forget(t_s);
  // Pass 1: the frame's hits.
  std::vector<size_t> hits;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double r = range_m[i];
    if (!std::isfinite(r) || !supported[size_t(i)] || r > free_range_m_) continue;
    const Vec3i c = cell_of(origin_m + directions.row(i).transpose().normalized() * r);
    if (contains(c)) hits.push_back(index(c));
  }
  std::sort(hits.begin(), hits.end());
  hits.erase(std::unique(hits.begin(), hits.end()), hits.end());
  for (size_t i : hits) set_occupied(i, t_s);
  // Pass 2: the free space before the returns; near occupied voxels without a hit clear.
  // Nothing nearer than the camera's minimum range is seen: a voxel counts from there on (the
  // camera's own voxel is not seen free by its own rays).
  const double half = 0.5 * resolution_m_;
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!frees.empty() && !frees[size_t(i)]) continue;
    const double r = range_m[i];
    const double length = std::isfinite(r) ? std::min(r - half, free_range_m_) : free_range_m_;
    if (!(length > 0.0)) continue;
    walk(origin_m, directions.row(i).transpose().normalized(), length, [&](size_t v, double t) {
      if (t < min_range_m_) return;
      const SeenState s = SeenState(states_[v]);
      if (s == SeenState::kUnknown) {
        set_free(v, t_s);
      } else if (s == SeenState::kOccupied && t <= clear_range_m_ &&
                 !std::binary_search(hits.begin(), hits.end(), v)) {
        set_free(v, t_s);
      }
    });
  }
}

void SeenSpace::mark_free(const PointsRef& centres, double radius_m, double t_s) {
  require_finite(centres, "SeenSpace.mark_free: centres");
  require(radius_m >= 0.0 && std::isfinite(radius_m),
          "SeenSpace.mark_free: radius_m must be finite and >= 0");
  require(std::isfinite(t_s), "SeenSpace.mark_free: t_s must be finite");
  const double r = radius_m / resolution_m_;
  for (Eigen::Index k = 0; k < centres.rows(); ++k) {
    const Vec3 p = (centres.row(k).transpose() - min_corner_m_) / resolution_m_;
    Vec3i lo, hi;
    for (int a = 0; a < 3; ++a) {
      centre_span(p[a], r, lo[a], hi[a]);
      lo[a] = std::max(lo[a], 0);
      hi[a] = std::min(hi[a], dims_[a] - 1);
    }
    for (int z = lo.z(); z <= hi.z(); ++z)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int x = lo.x(); x <= hi.x(); ++x) {
          if ((Vec3(x + 0.5, y + 0.5, z + 0.5) - p).squaredNorm() <= r * r + 1e-12)
            set_free(index(Vec3i(x, y, z)), t_s);
        }
  }
}

VecX SeenSpace::first_free_s(const PointsRef& points) const {
  require_finite(points, "SeenSpace.first_free_s: points");
  VecX out(points.rows());
  for (Eigen::Index k = 0; k < points.rows(); ++k) {
    const Vec3i c = cell_of(points.row(k).transpose());
    out[k] = contains(c) ? first_free_s_[index(c)] : kInf;
  }
  return out;
}

std::vector<uint8_t> SeenSpace::seen_free(const PointsRef& points, double radius_m) const {
  require_finite(points, "SeenSpace.seen_free: points");
  require(radius_m >= 0.0 && std::isfinite(radius_m),
          "SeenSpace.seen_free: radius_m must be finite and >= 0");
  const double r = radius_m / resolution_m_;
  std::vector<uint8_t> out(size_t(points.rows()), 0);
  for (Eigen::Index k = 0; k < points.rows(); ++k) {
    const Vec3i own = cell_of(points.row(k).transpose());
    if (state(own) != SeenState::kFree) continue;
    const Vec3 p = (points.row(k).transpose() - min_corner_m_) / resolution_m_;
    Vec3i lo, hi;
    for (int a = 0; a < 3; ++a) {
      lo[a] = int(std::floor(p[a] - r));
      hi[a] = int(std::floor(p[a] + r));
    }
    // Voxel (x, y, z) spans [x, x + 1) etc.: it is touched when its nearest point is within r.
    const auto gap = [](double q, int i) { return std::max({0.0, i - q, q - (i + 1)}); };
    bool free = true;
    for (int z = lo.z(); z <= hi.z() && free; ++z)
      for (int y = lo.y(); y <= hi.y() && free; ++y)
        for (int x = lo.x(); x <= hi.x() && free; ++x) {
          const double dx = gap(p.x(), x), dy = gap(p.y(), y), dz = gap(p.z(), z);
          if (dx * dx + dy * dy + dz * dz >= r * r) continue;
          free = state(Vec3i(x, y, z)) == SeenState::kFree;
        }
    out[size_t(k)] = free;
  }
  return out;
}

VecX SeenSpace::obstacle_distance(const PointsRef& points, double max_m) const {
  require_finite(points, "SeenSpace.obstacle_distance: points");
  require(max_m >= 0.0 && std::isfinite(max_m),
          "SeenSpace.obstacle_distance: max_m must be finite and >= 0");
  const double r = max_m / resolution_m_;
  VecX out = VecX::Constant(points.rows(), kInf);
  for (Eigen::Index k = 0; k < points.rows(); ++k) {
    const Vec3 p = (points.row(k).transpose() - min_corner_m_) / resolution_m_;
    Vec3i lo, hi;
    for (int a = 0; a < 3; ++a) {
      centre_span(p[a], r, lo[a], hi[a]);
      lo[a] = std::max(lo[a], 0);
      hi[a] = std::min(hi[a], dims_[a] - 1);
    }
    double best = r * r + 1e-12;
    bool found = false;
    for (int z = lo.z(); z <= hi.z(); ++z) {
      const double dz = z + 0.5 - p.z();
      if (dz * dz > best) continue;
      for (int y = lo.y(); y <= hi.y(); ++y) {
        const double dy = y + 0.5 - p.y();
        if (dz * dz + dy * dy > best) continue;
        const size_t row = index(Vec3i(0, y, z));
        for (int x = lo.x(); x <= hi.x(); ++x) {
          if (states_[row + size_t(x)] != uint8_t(SeenState::kOccupied)) continue;
          const double dx = x + 0.5 - p.x(), d2 = dx * dx + dy * dy + dz * dz;
          if (d2 <= best) best = d2, found = true;
        }
      }
    }
    if (found) out[k] = std::sqrt(best) * resolution_m_;
  }
  return out;
}

Points SeenSpace::occupied_centres() const {
  Points out(occupied_count_, 3);
  Eigen::Index n = 0;
  for (int z = 0; z < dims_.z(); ++z)
    for (int y = 0; y < dims_.y(); ++y)
      for (int x = 0; x < dims_.x(); ++x) {
        const Vec3i c(x, y, z);
        if (states_[index(c)] == uint8_t(SeenState::kOccupied))
          out.row(n++) = centre_of(c).transpose();
      }
  return out;
}

}  // namespace dronument
