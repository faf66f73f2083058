// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/mcl/scan_matcher.hpp"

#include <algorithm>
#include <cmath>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

// log(z_hit exp(-d^2 / 2 sigma^2) + z_rand) per distance code; p_unknown for unknown space.
std::vector<float> code_table(const FieldParams& f, double sigma_m) {
  std::vector<float> table(256);
  const double step = f.max_distance_m / 254.0;
  for (int c = 0; c < 255; ++c) {
    const double d = c * step;
    table[size_t(c)] =
        float(std::log(f.z_hit * std::exp(-0.5 * d * d / (sigma_m * sigma_m)) + f.z_rand));
  }
  table[LikelihoodField::kUnknownCode] = float(std::log(f.p_unknown));
  return table;
}

bool close_poses(const Pose4& a, const Pose4& b, double distinct_m, double distinct_yaw_rad) {
  return (a.p.head<2>() - b.p.head<2>()).norm() < distinct_m &&
         std::abs(wrap_angle(a.yaw - b.yaw)) < distinct_yaw_rad;
}

}  // namespace

CorrelativeMatcher::CorrelativeMatcher(const LikelihoodField& field,
                                       const std::vector<uint32_t>& flight_space,
                                       const MatcherParams& params)
    : field_(field), params_(params) {
  require(params.coarse_xy_m > 0 && params.coarse_yaw_rad > 0 && params.coarse_sigma_m > 0 &&
              params.fine_xy_m > 0 && params.fine_yaw_rad > 0 && params.layer_m > 0 &&
              params.refine_z_m >= 0,
          "matcher: steps, widths and layer_m must be positive, refine_z_m >= 0");
  require(params.candidates >= 1 && params.coarse_points >= 1 && params.distinct_m >= 0 &&
              params.distinct_yaw_rad >= 0,
          "matcher: candidates and coarse_points must be at least 1, distinct_m and "
          "distinct_yaw_rad >= 0");
  wide_ = code_table(field.params(), params.coarse_sigma_m);
  // The flight space at the centres of the coarse cells, each voxel with the floor below it.
  const double res = field.resolution_m();
  const Vec3& o = field.origin_m();
  const Vec3i& dims = field.dims();
  const int stride = std::max(1, int(std::lround(params.coarse_xy_m / res)));
  cells_x_ = size_t(dims.x() / stride + 1);
  cells_y_ = size_t(dims.y() / stride + 1);
  const size_t layer = size_t(dims.x()) * size_t(dims.y());
  for (uint32_t index : flight_space) {
    const int x = int(index % size_t(dims.x())), y = int((index % layer) / size_t(dims.x()));
    if (x % stride != stride / 2 || y % stride != stride / 2) continue;
    const Vec3 c = field.center_of(index);
    const double floor = field.floor_below(c, c.z() - o.z() + res);
    if (!std::isfinite(floor)) continue;
    columns_.push_back({float(c.x()), float(c.y()), float(c.z()), float(floor),
                        size_t(y / stride) * cells_x_ + size_t(x / stride)});
  }
  narrow_ = code_table(field.params(), field.params().sigma_hit_m);
}

double CorrelativeMatcher::score_with(const std::vector<Vec3>& points_h, const Pose4& pose,
                                      const std::vector<float>& table) const {
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  double sum = 0.0;
  for (const Vec3& q : points_h) {
    const Vec3 p(pose.p.x() + c * q.x() - s * q.y(), pose.p.y() + s * q.x() + c * q.y(),
                 pose.p.z() + q.z());
    sum += table[field_.code_at(p)];
  }
  return sum;
}

bool CorrelativeMatcher::same_hypothesis(const Pose4& a, const Pose4& b) const {
  return close_poses(a, b, params_.distinct_m, params_.distinct_yaw_rad);
}

double CorrelativeMatcher::score(const std::vector<Vec3>& points_h, const Pose4& pose) const {
  return score_with(points_h, pose, narrow_);
}

std::vector<CorrelativeMatcher::Cell> CorrelativeMatcher::candidates(double z_above_floor_m,
                                                                     double z_hint_m) const {
  // One candidate per coarse cell: the first column voxel of the cell in the layer.
  std::vector<char> taken(cells_x_ * cells_y_, 0);
  std::vector<Cell> out;
  const bool above_floor = std::isfinite(z_above_floor_m);
  for (const Column& c : columns_) {
    char& t = taken[c.cell];
    if (t) continue;
    double z = z_hint_m;
    if (above_floor) {
      if (!(std::abs(double(c.z) - double(c.floor) - z_above_floor_m) <= params_.layer_m)) continue;
      z = double(c.floor) + z_above_floor_m;
    } else if (!(std::abs(double(c.z) - z_hint_m) <= params_.layer_m)) {
      continue;
    }
    t = 1;
    out.push_back({Vec3(c.x, c.y, z), c.cell});
  }
  return out;
}

std::vector<Hypothesis> CorrelativeMatcher::search(const std::vector<Vec3>& points_h,
                                                   double z_above_floor_m, double z_hint_m) const {
  require(!points_h.empty(), "matcher: no endpoints to match");
  require(std::isfinite(z_above_floor_m) || std::isfinite(z_hint_m),
          "matcher: need a height above the floor or a height hint");
  const std::vector<Cell> cells = candidates(z_above_floor_m, z_hint_m);
  if (cells.empty()) return {};
  // The coarse grid scores a subset of the endpoints, evenly spread.
  std::vector<Vec3> coarse;
  const size_t want = std::min(points_h.size(), size_t(params_.coarse_points));
  for (size_t i = 0; i < want; ++i) coarse.push_back(points_h[i * points_h.size() / want]);
  const int yaws = std::max(1, int(std::lround(2.0 * M_PI / params_.coarse_yaw_rad)));
  const size_t ny = size_t(yaws);
  std::vector<float> scores(cells.size() * ny);
  std::vector<Vec3> turned(coarse.size());
  for (int k = 0; k < yaws; ++k) {
    const double yaw = -M_PI + 2.0 * M_PI * k / yaws;
    const double c = std::cos(yaw), s = std::sin(yaw);
    for (size_t i = 0; i < coarse.size(); ++i) {
      const Vec3& q = coarse[i];
      turned[i] = Vec3(c * q.x() - s * q.y(), s * q.x() + c * q.y(), q.z());
    }
    for (size_t j = 0; j < cells.size(); ++j) {
      float sum = 0.0f;
      for (const Vec3& q : turned) sum += wide_[field_.code_at(cells[j].p + q)];
      scores[j * ny + size_t(k)] = sum;
    }
  }
  // Peaks: poses no worse than their neighbours (8 cells around, the headings either side), so
  // that a ridge (an aisle the scans slide along) gives few candidates and other modes get room.
  std::vector<int> at(cells_x_ * cells_y_, -1);
  for (size_t j = 0; j < cells.size(); ++j) at[cells[j].cell] = int(j);
  struct Peak {
    float score;
    uint32_t cell, yaw;
  };
  std::vector<Peak> peaks;
  for (size_t j = 0; j < cells.size(); ++j) {
    const long cx = long(cells[j].cell % cells_x_), cy = long(cells[j].cell / cells_x_);
    for (size_t k = 0; k < ny; ++k) {
      const float v = scores[j * ny + k];
      bool peak = true;
      for (long dy = -1; dy <= 1 && peak; ++dy) {
        for (long dx = -1; dx <= 1 && peak; ++dx) {
          const long x = cx + dx, y = cy + dy;
          if (x < 0 || y < 0 || x >= long(cells_x_) || y >= long(cells_y_)) continue;
          const int n = at[size_t(y) * cells_x_ + size_t(x)];
          if (n < 0) continue;
          for (size_t dk = ny - 1; dk <= ny + 1 && peak; ++dk) {
            if (size_t(n) == j && dk == ny) continue;
            peak = scores[size_t(n) * ny + (k + dk) % ny] <= v;
          }
        }
      }
      if (peak) peaks.push_back({v, uint32_t(j), uint32_t(k)});
    }
  }
  std::sort(peaks.begin(), peaks.end(), [](const Peak& a, const Peak& b) {
    if (a.score != b.score) return a.score > b.score;
    return a.cell != b.cell ? a.cell < b.cell : a.yaw < b.yaw;
  });
  // Greedy suppression of poses that repeat a better one, then refinement of the survivors.
  std::vector<Pose4> picked;
  for (const Peak& c : peaks) {
    if (int(picked.size()) >= params_.candidates) break;
    const Pose4 pose{cells[c.cell].p, -M_PI + 2.0 * M_PI * c.yaw / yaws};
    bool repeat = false;
    for (const Pose4& p : picked)
      repeat = repeat || close_poses(p, pose, params_.coarse_distinct_m, params_.distinct_yaw_rad);
    if (!repeat) picked.push_back(pose);
  }
  std::vector<Hypothesis> out;
  for (const Pose4& p : picked) {
    const Hypothesis h = refine(points_h, p);
    bool repeat = false;
    for (Hypothesis& o : out) {
      if (!same_hypothesis(o.pose, h.pose)) continue;
      repeat = true;
      if (h.score > o.score) o = h;
    }
    if (!repeat) out.push_back(h);
  }
  std::sort(out.begin(), out.end(),
            [](const Hypothesis& a, const Hypothesis& b) { return a.score > b.score; });
  return out;
}

Hypothesis CorrelativeMatcher::refine(const std::vector<Vec3>& points_h,
                                      const Pose4& around) const {
  // A grid over half a coarse step and one heading step at twice the fine steps, the height
  // within refine_z_m, then a grid at the fine steps around the best.
  Hypothesis best{around, score(points_h, around)};
  for (int pass = 0; pass < 3; ++pass) {
    const Pose4 centre = best.pose;
    if (pass == 1) {
      // The height: the layer's (or the caller's) is a guess, and the walls differ with height.
      const int nz = int(std::ceil(params_.refine_z_m / params_.fine_xy_m));
      for (int k = -nz; k <= nz; ++k) {
        const Pose4 p{centre.p + Vec3(0.0, 0.0, k * params_.fine_xy_m), centre.yaw};
        const double sc = score(points_h, p);
        if (sc > best.score) best = {p, sc};
      }
      continue;
    }
    const double step_xy = (pass == 0 ? 2.0 : 1.0) * params_.fine_xy_m;
    const double step_yaw = (pass == 0 ? 2.0 : 1.0) * params_.fine_yaw_rad;
    const int nxy = pass == 0 ? int(std::ceil(0.5 * params_.coarse_xy_m / step_xy)) : 2;
    const int nyaw = pass == 0 ? int(std::ceil(params_.coarse_yaw_rad / step_yaw)) : 2;
    for (int a = -nyaw; a <= nyaw; ++a) {
      for (int i = -nxy; i <= nxy; ++i) {
        for (int j = -nxy; j <= nxy; ++j) {
          const Pose4 p{centre.p + Vec3(i * step_xy, j * step_xy, 0.0),
                        wrap_angle(centre.yaw + a * step_yaw)};
          const double sc = score(points_h, p);
          if (sc > best.score) best = {p, sc};
        }
      }
    }
  }
  return best;
}

}  // namespace dronument
