// SPDX-License-Identifier: BSD-3-Clause
// A* paths on a dense traversability grid, every segment within the elevation the front depth
// camera sees along (no vertical moves), shortcut greedily to few waypoints.
#pragma once

#include <cmath>
#include <cstdint>

#include "dronument/core/types.hpp"

namespace dronument {

struct GridPathParams {
  /// Every move and every shortcut climbs or descends at most this steeply (rad): the front
  /// depth camera must see where the vehicle goes.
  double max_elevation_rad = 25.0 * M_PI / 180.0;
  /// A start or goal in a non-traversable cell connects to the nearest traversable cell centre
  /// within this radius (m); that connecting segment is exempt from the elevation limit.
  double snap_radius_m = 1.0;
  /// Points (M x 3, map frame) whose cell, and every cell whose centre lies within
  /// `blocked_radius_m` of one, are not traversable (obstacles a camera saw).
  Points blocked = Points(0, 3);
  double blocked_radius_m = 0.0;
  long max_expansions = 5000000;  ///< A* gives up (no path) after this many expansions
};

/// Throws std::invalid_argument naming the first field out of range.
void validate(const GridPathParams& params);

/// A path for the vehicle's centre through `traversable` (nx * ny * nz bytes indexed [z][y][x],
/// x fastest; non-zero: the centre may be there; cell (i, j, k) spans min_corner_m + (i, j, k) *
/// resolution_m ... + resolution_m) from `start_m` to `goal_m`. A* (Hart, Nilsson & Raphael
/// 1968, Euclidean heuristic) over the 8 horizontal neighbours and the climbing and descending
/// moves (dx, dy, +-1), |dx|, |dy| <= 2, within the elevation limit, a move's midpoint cells
/// traversable; then greedy shortcuts: from each waypoint the farthest later one reachable
/// straight (traversable every resolution / 2, within the elevation limit). Returns the
/// waypoints (K x 3, first the raw start, last the raw goal), or 0 x 3 when no path exists, the
/// expansions run out, or the blocked cells leave no traversable cell within the snap radius of
/// the start or goal. Throws std::invalid_argument for a start or goal outside the grid or not
/// finite, or without a traversable cell of `traversable` within the snap radius.
Points plan_path(const uint8_t* traversable, int nx, int ny, int nz, const Vec3& min_corner_m,
                 double resolution_m, const Vec3& start_m, const Vec3& goal_m,
                 const GridPathParams& params = {});

/// Whether the straight segment a -> b lies in traversable cells (sampled every resolution / 2,
/// both ends included; outside the grid is not traversable) and climbs or descends at most
/// `max_elevation_rad` (ignored when negative).
bool segment_traversable(const uint8_t* traversable, int nx, int ny, int nz,
                         const Vec3& min_corner_m, double resolution_m, const Vec3& a_m,
                         const Vec3& b_m, double max_elevation_rad);

}  // namespace dronument
