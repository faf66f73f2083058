// SPDX-License-Identifier: BSD-3-Clause
// From surveyed points and their scanner stations to an occupancy map with free space.
#pragma once

#include "dronument/core/types.hpp"
#include "dronument/map/occupancy_map.hpp"

namespace dronument {

/// Builds the occupancy map of a survey: voxels (of `resolution_m`) that hold a point of
/// `p_map` are occupied; voxels that the beam from a point's station (row `station[i]` of
/// `station_origins_m`) to the point crosses are free unless occupied; the rest stay unknown.
/// Points with station -1 mark occupancy only. Beams longer than `max_range_m` carve nothing.
/// Occlusion shadows (behind pillars, under pews) stay unknown, as in a real survey.
OccupancyMap integrate_survey(const PointsRef& p_map, const Eigen::Ref<const IndexVector>& station,
                              const PointsRef& station_origins_m, double resolution_m,
                              double max_range_m);

}  // namespace dronument
