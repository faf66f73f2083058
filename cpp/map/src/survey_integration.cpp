// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/map/survey_integration.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

// Marks the voxels strictly between the origin's voxel (included) and the end voxel (excluded)
// free, except occupied ones: an integer 3-D DDA in grid units.
void carve(VoxelGrid& grid, const Vec3& origin_m, const Vec3& end_m) {
  const double res = grid.resolution_m();
  const Vec3 o = (origin_m - grid.origin_m()) / res, e = (end_m - grid.origin_m()) / res;
  const Vec3 d = e - o;
  Vec3i cell = o.array().floor().cast<int>();
  const Vec3i last = e.array().floor().cast<int>();
  Vec3i step;
  Vec3 t_next, t_delta;
  for (int a = 0; a < 3; ++a) {
    step[a] = d[a] > 0 ? 1 : (d[a] < 0 ? -1 : 0);
    t_delta[a] = step[a] != 0 ? std::abs(1.0 / d[a]) : INFINITY;
    t_next[a] = step[a] != 0 ? (cell[a] + (step[a] > 0) - o[a]) / d[a] : INFINITY;
  }
  auto& states = grid.states();
  const int max_steps = (last - cell).cwiseAbs().sum() + 1;
  for (int n = 0; n < max_steps && cell != last; ++n) {
    if (grid.contains(cell)) {
      uint8_t& s = states[grid.index(cell.x(), cell.y(), cell.z())];
      if (s != static_cast<uint8_t>(CellState::kOccupied))
        s = static_cast<uint8_t>(CellState::kFree);
    }
    const int a = t_next.x() < t_next.y() ? (t_next.x() < t_next.z() ? 0 : 2)
                                          : (t_next.y() < t_next.z() ? 1 : 2);
    if (t_next[a] > 1.0) break;
    cell[a] += step[a];
    t_next[a] += t_delta[a];
  }
}

}  // namespace

OccupancyMap integrate_survey(const PointsRef& p_map, const Eigen::Ref<const IndexVector>& station,
                              const PointsRef& station_origins_m, double resolution_m,
                              double max_range_m) {
  require(p_map.rows() > 0, "the survey has no points");
  require(station_origins_m.rows() < (1 << 15), "too many stations (at most 32767)");
  require(station.size() == p_map.rows(), "station must hold one index per point (" +
                                              std::to_string(p_map.rows()) + "), got " +
                                              std::to_string(station.size()));
  require_finite(p_map, "p_map");
  require_finite(station_origins_m, "station_origins_m");
  require_positive(resolution_m, "resolution_m");
  require_positive(max_range_m, "max_range_m");
  const Eigen::Index n_stations = station_origins_m.rows();
  Aabb box = Aabb::inverted();
  for (Eigen::Index i = 0; i < p_map.rows(); ++i) {
    const int s = station[i];
    require(s >= -1 && s < n_stations, [&] {
      return "station index " + std::to_string(s) + " of point " + std::to_string(i) +
             " is not -1 or a row of station_origins_m";
    });
    box.extend(p_map.row(i).transpose());
  }
  for (Eigen::Index s = 0; s < n_stations; ++s) box.extend(station_origins_m.row(s).transpose());
  box.min.array() -= 2 * resolution_m;
  box.max.array() += 2 * resolution_m;
  VoxelGrid grid(resolution_m, box);
  // One beam per (station, end voxel): many points share a voxel, the beam to its centre
  // carves the same free space.
  std::vector<uint64_t> beams;
  beams.reserve(size_t(p_map.rows()));
  for (Eigen::Index i = 0; i < p_map.rows(); ++i) {
    const Vec3i c = grid.cell_of(p_map.row(i).transpose());
    grid.set(c, CellState::kOccupied);
    if (station[i] >= 0)
      beams.push_back((uint64_t(station[i]) << 48) | grid.index(c.x(), c.y(), c.z()));
  }
  std::sort(beams.begin(), beams.end());
  beams.erase(std::unique(beams.begin(), beams.end()), beams.end());
  const uint64_t cell_mask = (uint64_t{1} << 48) - 1;
  const int64_t nx = grid.dims().x(), nxy = nx * grid.dims().y();
  for (const uint64_t beam : beams) {
    const Vec3 origin = station_origins_m.row(Eigen::Index(beam >> 48)).transpose();
    const int64_t c = int64_t(beam & cell_mask);
    const Vec3 end = grid.center_of(Vec3i(int(c % nx), int((c % nxy) / nx), int(c / nxy)));
    if ((end - origin).norm() <= max_range_m) carve(grid, origin, end);
  }
  return OccupancyMap::from_grid(grid);
}

}  // namespace dronument
