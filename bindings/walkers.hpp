// SPDX-License-Identifier: BSD-3-Clause
// People as the bindings take them: N x 9 rows (from xyz, to xyz, speed, radius, height).
#pragma once

#include <vector>

#include "common.hpp"
#include "dronument/sensors/scene.hpp"

namespace dronument::bindings {

using WalkerRows = Eigen::Ref<const Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>>;

inline std::vector<Walker> walkers_from(const WalkerRows& w) {
  std::vector<Walker> out;
  for (Eigen::Index i = 0; i < w.rows(); ++i) {
    out.push_back(Walker{Vec3(w(i, 0), w(i, 1), w(i, 2)), Vec3(w(i, 3), w(i, 4), w(i, 5)), w(i, 6),
                         w(i, 7), w(i, 8)});
  }
  return out;
}

}  // namespace dronument::bindings
