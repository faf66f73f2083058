// SPDX-License-Identifier: BSD-3-Clause
// Argument checks that throw std::invalid_argument with a message naming the problem.
#pragma once

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "dronument/core/types.hpp"

namespace dronument {

inline void require(bool condition, const std::string& message) {
  if (!condition) throw std::invalid_argument(message);
}
/// The same for a literal message: nothing is allocated unless it throws (for checks in loops).
inline void require(bool condition, const char* message) {
  if (!condition) throw std::invalid_argument(message);
}
/// The same with a message built only when the check fails (for checks on hot paths).
template <typename MakeMessage, typename = decltype(std::string(std::declval<MakeMessage&>()()))>
inline void require(bool condition, MakeMessage&& make_message) {
  if (!condition) throw std::invalid_argument(make_message());
}

/// Throws if any entry of `m` is NaN or infinite; `name` goes into the message.
template <typename Derived>
void require_finite(const Eigen::DenseBase<Derived>& m, const std::string& name) {
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    for (Eigen::Index c = 0; c < m.cols(); ++c) {
      if (!std::isfinite(m(r, c))) {
        throw std::invalid_argument(name + " has a non-finite value (NaN or inf) in row " +
                                    std::to_string(r));
      }
    }
  }
}

inline void require_positive(double value, const std::string& name) {
  if (!(value > 0.0) || !std::isfinite(value)) {
    throw std::invalid_argument(name + " must be a positive finite number, got " +
                                std::to_string(value));
  }
}

/// Checks a batch of rays: `origins` is 1 x 3 (shared) or N x 3, `directions` N x 3, all finite
/// and non-zero, `max_range_m` positive. Returns N.
inline Eigen::Index check_rays(const PointsRef& origins, const PointsRef& directions,
                               double max_range_m) {
  require(directions.rows() > 0, "directions is empty: pass at least one ray");
  require(origins.rows() == 1 || origins.rows() == directions.rows(),
          "origins must have one row or as many rows as directions (" +
              std::to_string(directions.rows()) + "), got " + std::to_string(origins.rows()));
  require_finite(origins, "origins");
  require_finite(directions, "directions");
  require_positive(max_range_m, "max_range_m");
  for (Eigen::Index i = 0; i < directions.rows(); ++i) {
    if (!(directions.row(i).squaredNorm() > 1e-24)) {
      throw std::invalid_argument("directions row " + std::to_string(i) +
                                  " is zero: a ray needs a direction");
    }
  }
  return directions.rows();
}

}  // namespace dronument
