// SPDX-License-Identifier: BSD-3-Clause
// The rooms the C++ tests share.
#pragma once

#include <string>
#include <vector>

#include "dronument/world/world.hpp"

namespace dronument::testing {

/// A closed 10 x 6 x 4 m room, walls 0.2 m thick, inner faces at x = 0, 10; y = 0, 6; z = 0, 4
/// (the same room as tests/python/conftest.py). Walls are labelled when `labelled`.
inline World box_room(bool labelled = true) {
  auto box = [&](Vec3 lo, Vec3 hi, const char* label) {
    return Primitive::make_box(lo, hi, labelled ? label : "");
  };
  std::vector<Primitive> p;
  p.push_back(box({-0.2, -0.2, -0.2}, {10.2, 6.2, 0.0}, "floor"));
  p.push_back(box({-0.2, -0.2, 4.0}, {10.2, 6.2, 4.2}, "ceiling"));
  p.push_back(box({-0.2, -0.2, 0.0}, {0.0, 6.2, 4.0}, "west"));
  p.push_back(box({10.0, -0.2, 0.0}, {10.2, 6.2, 4.0}, "east"));
  p.push_back(box({0.0, -0.2, 0.0}, {10.0, 0.0, 4.0}, "south"));
  p.push_back(box({0.0, 6.0, 0.0}, {10.0, 6.2, 4.0}, "north"));
  return World(p, "room");
}

}  // namespace dronument::testing
