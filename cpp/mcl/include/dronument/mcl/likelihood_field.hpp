// SPDX-License-Identifier: BSD-3-Clause
// The MCL's fast observation model: the log-likelihood of a beam endpoint looked up in a grid
// precomputed from the map's Euclidean distance field (one byte per voxel, one table of 256
// values), with unknown space and the vehicle's own position handled explicitly.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "dronument/map/occupancy_map.hpp"

namespace dronument {

/// Per-beam likelihood of an endpoint at distance d from the nearest occupied voxel:
/// p(d) = z_hit exp(-d^2 / (2 sigma^2)) + z_rand (Thrun et al., "likelihood field"), used as
/// its logarithm. Endpoints in unknown space farther than `unknown_after_m` from any occupied
/// voxel get p = `p_unknown` instead (the map cannot say); endpoints outside the map's grid count
/// as far from everything. A vehicle position inside an occupied
/// voxel, or outside the map, adds `log_penalty_occupied`; in unknown space `log_penalty_unknown`.
struct FieldParams {
  double sigma_hit_m = 0.15;
  double z_hit = 0.95;
  double z_rand = 0.05;
  double max_distance_m = 1.0;  ///< distances are clamped here (p is flat beyond 3 sigma anyway)
  double unknown_after_m = 0.3;
  double p_unknown = 0.2;
  double log_penalty_occupied = -12.0;
  double log_penalty_unknown = -2.0;
};

class LikelihoodField {
 public:
  /// Builds from the map's voxel grid and distance field (computed on first use and cached
  /// by the map). Throws std::invalid_argument for bad parameters or a map without free space.
  LikelihoodField(const OccupancyMap& map, const FieldParams& params = {});

  /// Rebuilds the 256-entry table for a likelihood of width `sigma_m` (the grid stays).
  void set_sigma(double sigma_m);
  double sigma_m() const { return sigma_m_; }
  const FieldParams& params() const { return params_; }
  /// Log-likelihood of an endpoint at `p_map`.
  float log_likelihood(const Vec3& p_map) const { return table_[code_at(p_map)]; }
  /// Log penalty of the vehicle being at `p_map` (0 in free space).
  float position_penalty(const Vec3& p_map) const;

  /// Code of the voxel holding p (the outside of the grid reads as far from everything).
  uint8_t code_at(const Vec3& p_map) const {
    const double fx = (p_map.x() - origin_m_.x()) * inv_res_,
                 fy = (p_map.y() - origin_m_.y()) * inv_res_,
                 fz = (p_map.z() - origin_m_.z()) * inv_res_;
    if (!(fx >= 0 && fy >= 0 && fz >= 0 && fx < dims_.x() && fy < dims_.y() && fz < dims_.z()))
      return kFarCode;
    return codes_[(size_t(int(fz)) * dims_.y() + size_t(int(fy))) * dims_.x() + size_t(int(fx))];
  }
  const std::array<float, 256>& table() const { return table_; }
  const std::vector<uint8_t>& codes() const { return codes_; }
  const std::vector<uint8_t>& states() const { return states_; }
  const Vec3& origin_m() const { return origin_m_; }
  const Vec3i& dims() const { return dims_; }
  double resolution_m() const { return res_; }
  /// Free voxels with at least `clearance_m` to the nearest occupied voxel and a floor (an
  /// occupied voxel) at most `max_height_m` below, at least `min_height_m` above it: where a
  /// vehicle may fly. Voxel indices into the grid.
  std::vector<uint32_t> flight_space(double clearance_m, double min_height_m,
                                     double max_height_m) const;
  /// Height of the first occupied voxel's top face below `p_map`, searching at most `max_depth_m`;
  /// NaN if none.
  double floor_below(const Vec3& p_map, double max_depth_m) const;
  Vec3 center_of(uint32_t index) const;
  static constexpr uint8_t kUnknownCode = 255;
  static constexpr uint8_t kFarCode = 254;  ///< max_distance_m or more from any occupied voxel

 private:
  FieldParams params_;
  double sigma_m_ = 0.0;
  double res_, inv_res_;
  Vec3 origin_m_;
  Vec3i dims_;
  std::vector<uint8_t> codes_;   // quantized distance 0..254, or kUnknownCode
  std::vector<uint8_t> states_;  // CellState per voxel
  std::array<float, 256> table_{};
};

}  // namespace dronument
