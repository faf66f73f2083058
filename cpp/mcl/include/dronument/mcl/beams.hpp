// SPDX-License-Identifier: BSD-3-Clause
// One observation for the MCL: lidar beams and rangefinder readings placed in 3-D in the
// vehicle's heading frame (attitude tilt applied, heading not), each with its own origin.
#pragma once

#include <vector>

#include "dronument/core/types.hpp"

namespace dronument {

/// Beam i starts at offset_h[i] (relative to the body origin, heading frame: x forward in the
/// horizontal plane, z up), points along the unit dir_h[i] and measured range_m[i]. A beam
/// without a return has range_m = +inf (used only by the beam model). `weight` scales a beam's
/// log-likelihood (rangefinders count for more than one lidar beam).
struct BeamSet {
  std::vector<Vec3> offset_h;
  std::vector<Vec3> dir_h;
  std::vector<double> range_m;
  std::vector<float> weight;

  size_t size() const { return range_m.size(); }
  void add(const Vec3& offset, const Vec3& dir, double range, float w = 1.0f) {
    offset_h.push_back(offset);
    dir_h.push_back(dir);
    range_m.push_back(range);
    weight.push_back(w);
  }
  void clear() {
    offset_h.clear();
    dir_h.clear();
    range_m.clear();
    weight.clear();
  }
};

}  // namespace dronument
