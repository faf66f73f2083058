// SPDX-License-Identifier: BSD-3-Clause
// Correlative scan matching over the whole map (global proposals and the ambiguity check): a
// bundle of lidar endpoints in the vehicle's heading frame is scored at every pose of a coarse
// grid over the flight space (one height layer above the floor, every heading) on a widened
// likelihood field; the best distinct peaks of that grid are refined on the narrow one.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include "dronument/core/pose.hpp"
#include "dronument/mcl/likelihood_field.hpp"

namespace dronument {

struct MatcherParams {
  double coarse_xy_m = 0.5;        ///< position step of the global grid
  double coarse_yaw_rad = 0.0873;  ///< heading step of the global grid (5 deg)
  double coarse_sigma_m = 0.5;     ///< likelihood width of the global grid (covers its steps)
  double fine_xy_m = 0.05;         ///< position step of the refinement
  double fine_yaw_rad = 0.0175;    ///< heading step of the refinement (1 deg)
  int coarse_points = 90;          ///< endpoints scored on the global grid (evenly picked)
  int candidates = 32;             ///< distinct coarse peaks refined
  /// Coarse peaks closer than this (and turned less than distinct_yaw_rad) are one candidate: an
  /// aisle the scans slide along must not take every candidate.
  double coarse_distinct_m = 2.0;
  double distinct_m = 1.0;         ///< poses closer than this ...
  double distinct_yaw_rad = 0.35;  ///< ... and turned less than this are one hypothesis
  double layer_m = 0.3;     ///< candidate positions: within this of the height above the floor
  double refine_z_m = 0.3;  ///< the refinement searches the height within this
};

/// A pose the bundle fits, with its score: the summed log-likelihood of the endpoints on the
/// narrow field (higher is better).
struct Hypothesis {
  Pose4 pose;
  double score = -std::numeric_limits<double>::infinity();
};

class CorrelativeMatcher {
 public:
  /// `field` must outlive the matcher; `flight_space` holds voxel indices of its grid.
  CorrelativeMatcher(const LikelihoodField& field, const std::vector<uint32_t>& flight_space,
                     const MatcherParams& params = {});

  /// The best distinct poses for endpoints `points_h` (heading frame, relative to the body
  /// origin), best first. Positions lie `z_above_floor_m` above the map's floor when that is
  /// finite, else at heights within layer_m of `z_hint_m`. Empty when no candidate exists.
  std::vector<Hypothesis> search(const std::vector<Vec3>& points_h, double z_above_floor_m,
                                 double z_hint_m) const;
  /// The best pose near `around` (half a coarse step, one heading step, refine_z_m in height) on
  /// the narrow field.
  Hypothesis refine(const std::vector<Vec3>& points_h, const Pose4& around) const;
  /// Summed narrow log-likelihood of the endpoints at `pose`.
  double score(const std::vector<Vec3>& points_h, const Pose4& pose) const;
  const MatcherParams& params() const { return params_; }
  /// Whether two poses are one hypothesis: closer than distinct_m and turned less than
  /// distinct_yaw_rad.
  bool same_hypothesis(const Pose4& a, const Pose4& b) const;

 private:
  double score_with(const std::vector<Vec3>& points_h, const Pose4& pose,
                    const std::vector<float>& table) const;
  struct Cell {
    Vec3 p;       // a candidate position
    size_t cell;  // its coarse cell
  };
  std::vector<Cell> candidates(double z_above_floor_m, double z_hint_m) const;

  struct Column {
    float x, y, z, floor;  // a flight-space voxel's centre and the floor below it
    size_t cell;           // its coarse cell
  };
  const LikelihoodField& field_;
  std::vector<Column> columns_;
  size_t cells_x_ = 0, cells_y_ = 0;
  MatcherParams params_;
  std::vector<float> wide_, narrow_;  // log-likelihood per distance code
};

}  // namespace dronument
