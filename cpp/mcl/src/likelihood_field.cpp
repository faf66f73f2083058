// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/mcl/likelihood_field.hpp"

#include <cmath>
#include <limits>

#include "dronument/core/check.hpp"

namespace dronument {

LikelihoodField::LikelihoodField(const OccupancyMap& map, const FieldParams& params)
    : params_(params) {
  require_positive(params.sigma_hit_m, "likelihood field: sigma_hit_m");
  require_positive(params.max_distance_m, "likelihood field: max_distance_m");
  require(params.z_hit >= 0 && params.z_rand > 0 && params.p_unknown > 0,
          "likelihood field: z_hit must be >= 0, z_rand and p_unknown > 0");
  require(params.log_penalty_occupied <= 0 && params.log_penalty_unknown <= 0,
          "likelihood field: position penalties are log factors <= 0");
  const VoxelGrid& grid = map.grid();
  const DistanceField& field = map.distance_field();
  res_ = grid.resolution_m();
  inv_res_ = 1.0 / res_;
  origin_m_ = grid.origin_m();
  dims_ = grid.dims();
  states_ = grid.states();
  codes_.resize(states_.size());
  const double step = params.max_distance_m / 254.0;
  size_t free_cells = 0;
  for (size_t i = 0; i < states_.size(); ++i) {
    const double d = std::min(double(field.at(i)), params.max_distance_m);
    const auto state = static_cast<CellState>(states_[i]);
    free_cells += state == CellState::kFree;
    codes_[i] = state == CellState::kUnknown && d > params.unknown_after_m
                    ? kUnknownCode
                    : uint8_t(std::lround(d / step));
  }
  require(free_cells > 0,
          "the map has no free space: prepare it from a survey with scanner stations "
          "(free space is carved along the beams) before localizing in it");
  set_sigma(params.sigma_hit_m);
}

void LikelihoodField::set_sigma(double sigma_m) {
  require_positive(sigma_m, "likelihood field: sigma_m");
  sigma_m_ = sigma_m;
  const double step = params_.max_distance_m / 254.0;
  for (int c = 0; c < 255; ++c) {
    const double d = c * step;
    table_[size_t(c)] = float(
        std::log(params_.z_hit * std::exp(-0.5 * d * d / (sigma_m * sigma_m)) + params_.z_rand));
  }
  table_[kUnknownCode] = float(std::log(params_.p_unknown));
}

float LikelihoodField::position_penalty(const Vec3& p_map) const {
  const Vec3i c = ((p_map - origin_m_) * inv_res_).array().floor().cast<int>();
  if ((c.array() < 0).any() || (c.array() >= dims_.array()).any())
    return float(params_.log_penalty_occupied);
  switch (
      static_cast<CellState>(states_[(size_t(c.z()) * dims_.y() + c.y()) * dims_.x() + c.x()])) {
    case CellState::kFree:
      return 0.0f;
    case CellState::kOccupied:
      return float(params_.log_penalty_occupied);
    default:
      return float(params_.log_penalty_unknown);
  }
}

std::vector<uint32_t> LikelihoodField::flight_space(double clearance_m, double min_height_m,
                                                    double max_height_m) const {
  require(clearance_m >= 0 && min_height_m >= 0 && max_height_m > min_height_m,
          "flight space: need clearance_m >= 0 and 0 <= min_height_m < max_height_m");
  const double step = params_.max_distance_m / 254.0;
  const int need = int(std::ceil(std::min(clearance_m, params_.max_distance_m) / step));
  const int below_min = int(std::ceil(min_height_m * inv_res_)),
            below_max = int(std::floor(max_height_m * inv_res_));
  std::vector<uint32_t> out;
  const size_t layer = size_t(dims_.x()) * dims_.y();
  for (int y = 0; y < dims_.y(); ++y)
    for (int x = 0; x < dims_.x(); ++x) {
      int floor_z = -1;  // last occupied voxel seen going up this column
      for (int z = 0; z < dims_.z(); ++z) {
        const size_t i = size_t(z) * layer + size_t(y) * dims_.x() + x;
        const auto state = static_cast<CellState>(states_[i]);
        if (state == CellState::kOccupied) {
          floor_z = z;
          continue;
        }
        if (state != CellState::kFree || floor_z < 0 || codes_[i] < need) continue;
        const int height = z - floor_z;
        if (height >= below_min && height <= below_max) out.push_back(uint32_t(i));
      }
    }
  require(!out.empty(), "the map has no free space at flying heights (clearance " +
                            std::to_string(clearance_m) + " m, " + std::to_string(min_height_m) +
                            "-" + std::to_string(max_height_m) + " m above a floor)");
  return out;
}

double LikelihoodField::floor_below(const Vec3& p_map, double max_depth_m) const {
  const Vec3i c = ((p_map - origin_m_) * inv_res_).array().floor().cast<int>();
  if (c.x() < 0 || c.y() < 0 || c.x() >= dims_.x() || c.y() >= dims_.y())
    return std::numeric_limits<double>::quiet_NaN();
  const int steps = int(std::ceil(max_depth_m * inv_res_));
  for (int z = std::min(c.z(), dims_.z() - 1), k = 0; z >= 0 && k <= steps; --z, ++k) {
    if (static_cast<CellState>(states_[(size_t(z) * dims_.y() + c.y()) * dims_.x() + c.x()]) ==
        CellState::kOccupied) {
      return origin_m_.z() + (z + 1) * res_;
    }
  }
  return std::numeric_limits<double>::quiet_NaN();
}

Vec3 LikelihoodField::center_of(uint32_t index) const {
  const size_t layer = size_t(dims_.x()) * dims_.y();
  const int z = int(index / layer), y = int((index % layer) / dims_.x()),
            x = int(index % dims_.x());
  return origin_m_ + (Vec3(x, y, z).array() + 0.5).matrix() * res_;
}

}  // namespace dronument
