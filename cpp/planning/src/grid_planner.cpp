// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/planning/grid_planner.hpp"

#include <algorithm>
#include <cstdio>
#include <limits>
#include <queue>
#include <string>
#include <vector>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

struct Grid {
  const uint8_t* cells;
  Vec3i n;
  Vec3 min_corner_m;
  double resolution_m;

  size_t index(int x, int y, int z) const {
    return (size_t(z) * size_t(n.y()) + size_t(y)) * size_t(n.x()) + size_t(x);
  }
  bool contains(const Vec3i& c) const {
    return (c.array() >= 0).all() && (c.array() < n.array()).all();
  }
  Vec3i cell_of(const Vec3& p_m) const {
    return ((p_m - min_corner_m) / resolution_m).array().floor().cast<int>();
  }
  Vec3 centre_of(const Vec3i& c) const {
    return min_corner_m + (c.cast<double>().array() + 0.5).matrix() * resolution_m;
  }
  bool free(const Vec3i& c) const { return contains(c) && cells[index(c.x(), c.y(), c.z())]; }
};

Grid make_grid(const uint8_t* cells, int nx, int ny, int nz, const Vec3& min_corner_m,
               double resolution_m) {
  require(cells != nullptr, "traversable must not be null");
  require(nx > 0 && ny > 0 && nz > 0, "the traversable grid's shape must be positive");
  require_finite(min_corner_m.transpose(), "min_corner_m");
  require_positive(resolution_m, "resolution_m");
  return Grid{cells, Vec3i(nx, ny, nz), min_corner_m, resolution_m};
}

bool elevation_ok(const Vec3& a, const Vec3& b, double max_elevation_rad) {
  if (max_elevation_rad < 0.0) return true;
  const Vec3 d = b - a;
  return std::atan2(std::abs(d.z()), d.head<2>().norm()) <= max_elevation_rad + 1e-9;
}

bool segment_ok(const Grid& grid, const Vec3& a, const Vec3& b, double max_elevation_rad) {
  if (!elevation_ok(a, b, max_elevation_rad)) return false;
  const double length = (b - a).norm();
  const int n = std::max(int(std::ceil(length / (0.5 * grid.resolution_m))), 1);
  for (int k = 0; k <= n; ++k)
    if (!grid.free(grid.cell_of(a + (b - a) * (double(k) / n)))) return false;
  return true;
}

std::string text(const Vec3& p) {
  char s[96];
  std::snprintf(s, sizeof s, "(%.3f, %.3f, %.3f)", p.x(), p.y(), p.z());
  return s;
}

// A move between cell centres, its length (cells) and the cells its midpoint touches (both
// neighbours of a half-integer coordinate) besides its ends: they must be traversable too.
struct Move {
  Vec3i d;
  float cost;
  std::vector<Vec3i> crossed;
};

std::vector<Move> moves(double max_elevation_rad) {
  std::vector<Move> out;
  auto add = [&](int dx, int dy, int dz) {
    Move m{Vec3i(dx, dy, dz), float(Vec3(dx, dy, dz).norm()), {}};
    int lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = int(std::floor(0.5 * m.d[a]));
      hi[a] = int(std::ceil(0.5 * m.d[a]));
    }
    for (int x = lo[0]; x <= hi[0]; ++x)
      for (int y = lo[1]; y <= hi[1]; ++y)
        for (int z = lo[2]; z <= hi[2]; ++z) {
          const Vec3i c(x, y, z);
          if (c != Vec3i::Zero() && c != m.d) m.crossed.push_back(c);
        }
    out.push_back(std::move(m));
  };
  for (int dy = -1; dy <= 1; ++dy)
    for (int dx = -1; dx <= 1; ++dx)
      if (dx != 0 || dy != 0) add(dx, dy, 0);
  for (int dz = -1; dz <= 1; dz += 2)
    for (int dy = -2; dy <= 2; ++dy)
      for (int dx = -2; dx <= 2; ++dx) {
        if (dx == 0 && dy == 0) continue;
        if (std::atan(1.0 / std::hypot(dx, dy)) <= max_elevation_rad + 1e-12) add(dx, dy, dz);
      }
  return out;
}

// The traversable cell nearest `p` within `radius_m` (its own when traversable), or (-1, -1, -1).
Vec3i nearest_free(const Grid& grid, const Vec3i& own, const Vec3& p, double radius_m) {
  if (grid.free(own)) return own;
  const int reach = int(std::ceil(radius_m / grid.resolution_m)) + 1;
  double best = radius_m * radius_m + 1e-12;
  Vec3i found(-1, -1, -1);
  for (int z = own.z() - reach; z <= own.z() + reach; ++z)
    for (int y = own.y() - reach; y <= own.y() + reach; ++y)
      for (int x = own.x() - reach; x <= own.x() + reach; ++x) {
        const Vec3i c(x, y, z);
        if (!grid.free(c)) continue;
        const double d2 = (grid.centre_of(c) - p).squaredNorm();
        if (d2 <= best) best = d2, found = c;
      }
  return found;
}

// The traversable cell the path starts or ends in: `p`'s own, else the nearest centre within
// the snap radius. Input the map rules out (outside the grid, nothing traversable near it)
// throws; when only the blocked cells (`blocked`, the grid with them removed) leave nothing
// near it, (-1, -1, -1): no path now.
Vec3i snap(const Grid& map, const Grid& blocked, const Vec3& p, double radius_m, const char* name) {
  require(p.allFinite(), [&] { return std::string("plan_path: ") + name + " is not finite"; });
  const Vec3i own = map.cell_of(p);
  require(map.contains(own), [&] {
    return std::string("plan_path: the ") + name + " " + text(p) + " is outside the grid " +
           text(map.min_corner_m) + " - " +
           text(map.min_corner_m + map.n.cast<double>() * map.resolution_m);
  });
  const Vec3i found = nearest_free(map, own, p, radius_m);
  require(found.x() >= 0, [&] {
    return std::string("plan_path: no traversable cell within snap_radius_m (") +
           std::to_string(radius_m) + " m) of the " + name + " " + text(p);
  });
  return blocked.cells == map.cells ? found : nearest_free(blocked, own, p, radius_m);
}

struct Open {
  float f, g;
  uint32_t cell;
  // The heap's order: smallest f first, at equal f the deepest (largest g).
  bool operator>(const Open& o) const { return f > o.f || (f == o.f && g < o.g); }
};

// A* from cell `s` to cell `t`; the cells of the path (empty when none or out of expansions).
std::vector<Vec3i> search(const Grid& grid, const Vec3i& s, const Vec3i& t,
                          const std::vector<Move>& ms, long max_expansions) {
  const size_t n = size_t(grid.n.prod());
  constexpr float kInf = std::numeric_limits<float>::infinity();
  std::vector<float> g(n, kInf);
  std::vector<uint32_t> parent(n, 0);
  std::vector<uint8_t> closed(n, 0);
  auto heuristic = [&](int x, int y, int z) { return float(Vec3(x, y, z).cast<double>().norm()); };
  std::priority_queue<Open, std::vector<Open>, std::greater<Open>> open;
  const size_t start = grid.index(s.x(), s.y(), s.z()), goal = grid.index(t.x(), t.y(), t.z());
  g[start] = 0.0f;
  open.push({heuristic(t.x() - s.x(), t.y() - s.y(), t.z() - s.z()), 0.0f, uint32_t(start)});
  const size_t nx = size_t(grid.n.x()), nxy = nx * size_t(grid.n.y());
  long expansions = 0;
  while (!open.empty()) {
    const Open top = open.top();
    open.pop();
    if (closed[top.cell]) continue;
    if (top.cell == goal) break;
    if (++expansions > max_expansions) return {};
    closed[top.cell] = 1;
    const int z = int(top.cell / nxy), y = int((top.cell % nxy) / nx), x = int(top.cell % nx);
    for (const Move& m : ms) {
      const Vec3i c(x + m.d.x(), y + m.d.y(), z + m.d.z());
      if (!grid.contains(c)) continue;
      const size_t i = grid.index(c.x(), c.y(), c.z());
      if (closed[i] || !grid.cells[i]) continue;
      const float through = top.g + m.cost;
      if (through >= g[i]) continue;
      bool clear = true;
      for (const Vec3i& k : m.crossed)
        if (!grid.cells[grid.index(x + k.x(), y + k.y(), z + k.z())]) clear = false;
      if (!clear) continue;
      g[i] = through;
      parent[i] = top.cell;
      open.push(
          {through + heuristic(t.x() - c.x(), t.y() - c.y(), t.z() - c.z()), through, uint32_t(i)});
    }
  }
  if (g[goal] == kInf) return {};
  std::vector<Vec3i> cells;
  for (size_t i = goal;; i = parent[i]) {
    cells.emplace_back(int(i % nx), int((i % nxy) / nx), int(i / nxy));
    if (i == start) break;
  }
  std::reverse(cells.begin(), cells.end());
  return cells;
}

// Greedy shortcuts: from each waypoint the farthest later one reachable straight; the next one
// is always reachable (an A* move, or the exempt connection of the raw start or goal).
Points shortcut(const Grid& grid, const std::vector<Vec3>& w, double max_elevation_rad) {
  std::vector<Vec3> out{w.front()};
  for (size_t i = 0; i + 1 < w.size();) {
    size_t j = w.size() - 1;
    while (j > i + 1 && !segment_ok(grid, w[i], w[j], max_elevation_rad)) --j;
    out.push_back(w[j]);
    i = j;
  }
  Points p(Eigen::Index(out.size()), 3);
  for (size_t k = 0; k < out.size(); ++k) p.row(Eigen::Index(k)) = out[k].transpose();
  return p;
}

}  // namespace

void validate(const GridPathParams& p) {
  require(p.max_elevation_rad > 0.0 && p.max_elevation_rad < 0.5 * M_PI,
          "GridPathParams.max_elevation_rad must be in (0, pi/2): no vertical moves");
  require(p.snap_radius_m >= 0.0 && std::isfinite(p.snap_radius_m),
          "GridPathParams.snap_radius_m must be finite and >= 0");
  require(p.blocked_radius_m >= 0.0 && std::isfinite(p.blocked_radius_m),
          "GridPathParams.blocked_radius_m must be finite and >= 0");
  require_finite(p.blocked, "GridPathParams.blocked");
  require(p.max_expansions > 0, "GridPathParams.max_expansions must be positive");
}

bool segment_traversable(const uint8_t* traversable, int nx, int ny, int nz,
                         const Vec3& min_corner_m, double resolution_m, const Vec3& a_m,
                         const Vec3& b_m, double max_elevation_rad) {
  const Grid grid = make_grid(traversable, nx, ny, nz, min_corner_m, resolution_m);
  require(a_m.allFinite() && b_m.allFinite(), "segment_traversable: a and b must be finite");
  return segment_ok(grid, a_m, b_m, max_elevation_rad);
}

Points plan_path(const uint8_t* traversable, int nx, int ny, int nz, const Vec3& min_corner_m,
                 double resolution_m, const Vec3& start_m, const Vec3& goal_m,
                 const GridPathParams& params) {
  validate(params);
  const Grid map = make_grid(traversable, nx, ny, nz, min_corner_m, resolution_m);
  Grid grid = map;
  // The cells near what a camera saw are not traversable: on a copy of the grid.
  std::vector<uint8_t> cells;
  if (params.blocked.rows() > 0) {
    cells.assign(traversable, traversable + grid.n.prod());
    const double r = params.blocked_radius_m / resolution_m;
    for (Eigen::Index k = 0; k < params.blocked.rows(); ++k) {
      const Vec3 p = (params.blocked.row(k).transpose() - min_corner_m) / resolution_m;
      const Vec3i own = p.array().floor().cast<int>();
      if (grid.contains(own)) cells[grid.index(own.x(), own.y(), own.z())] = 0;
      Vec3i lo, hi;
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::max(int(std::ceil(p[a] - r - 0.5)), 0);
        hi[a] = std::min(int(std::floor(p[a] + r - 0.5)), grid.n[a] - 1);
      }
      for (int z = lo.z(); z <= hi.z(); ++z)
        for (int y = lo.y(); y <= hi.y(); ++y)
          for (int x = lo.x(); x <= hi.x(); ++x)
            if ((Vec3(x + 0.5, y + 0.5, z + 0.5) - p).squaredNorm() <= r * r + 1e-12)
              cells[grid.index(x, y, z)] = 0;
    }
    grid.cells = cells.data();
  }
  const Vec3i s = snap(map, grid, start_m, params.snap_radius_m, "start");
  const Vec3i t = snap(map, grid, goal_m, params.snap_radius_m, "goal");
  if (s.x() < 0 || t.x() < 0) return Points(0, 3);  // what a camera saw closes the start or goal
  const std::vector<Vec3i> path =
      search(grid, s, t, moves(params.max_elevation_rad), params.max_expansions);
  if (path.empty()) return Points(0, 3);
  std::vector<Vec3> w{start_m};
  for (const Vec3i& c : path) w.push_back(grid.centre_of(c));
  w.push_back(goal_m);
  // No zero-length legs (a raw start or goal at its cell's centre).
  std::vector<Vec3> unique{w.front()};
  for (size_t k = 1; k < w.size(); ++k)
    if ((w[k] - unique.back()).norm() > 1e-9 || k + 1 == w.size()) unique.push_back(w[k]);
  if (unique.size() >= 3 && (unique[unique.size() - 1] - unique[unique.size() - 2]).norm() <= 1e-9)
    unique.erase(unique.end() - 2);
  return shortcut(grid, unique, params.max_elevation_rad);
}

}  // namespace dronument
