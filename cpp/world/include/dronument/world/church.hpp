// SPDX-License-Identifier: BSD-3-Clause
// Procedural historical interior: a basilica church, the default simulated world.
#pragma once

#include <cstdint>

#include "dronument/world/world.hpp"

namespace dronument {

/// Size parameters of the procedural church (metres). The floor is z = 0, the nave runs along
/// +x from the west facade (x = 0) to the apse, the centre line is y = 0.
struct ChurchParams {
  double nave_length_m = 30.0;  ///< west facade to the apse chord
  double nave_width_m = 10.0;   ///< between the arcades; also the vault's span
  double aisle_width_m = 4.0;   ///< each side aisle
  double nave_height_m = 10.0;  ///< springing line of the barrel vault (crown at + width / 2)
  double aisle_height_m = 7.0;  ///< flat aisle ceilings
  int bays = 6;                 ///< arcade bays; bays - 1 pillars per side
  bool choir_loft = true;       ///< west gallery (balcony) with organ
  uint64_t seed = 0;            ///< furniture layout and small dimension jitter
};

/// Builds the church: nave with barrel vault, side aisles, pillar arcades, clerestory and aisle
/// windows (openings glazed with glass panes that lasers pass through), west door and a side door,
/// apse with half dome, altar and retable, pews, choir loft, pulpit, chandeliers on thin ropes
/// (Material::kThin) and seeded furniture (confessionals, statues). The same parameters give the
/// same world.
World make_church(const ChurchParams& params = {});

}  // namespace dronument
