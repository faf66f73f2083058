// SPDX-License-Identifier: BSD-3-Clause
// A world made of a map's occupied voxels, merged into few boxes: real buildings known only as
// occupancy maps (geb079) become worlds that simulated sensors can fly through.
#pragma once

#include <string>

#include "dronument/world/world.hpp"

namespace dronument {

/// Boxes covering exactly the occupied voxels of `map` (runs along x merged across y, then
/// across z). Throws std::invalid_argument for a map without occupied voxels.
World voxel_world(const OccupancyMap& map, const std::string& name = "voxel world");

}  // namespace dronument
