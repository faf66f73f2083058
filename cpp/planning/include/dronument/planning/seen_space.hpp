// SPDX-License-Identifier: BSD-3-Clause
// What a depth camera has seen: a dense voxel grid (map frame) of unknown, free and occupied
// space, with the time each voxel was first seen free.
#pragma once

#include <cstdint>
#include <deque>
#include <limits>
#include <unordered_map>
#include <utility>
#include <vector>

#include "dronument/core/types.hpp"

namespace dronument {

enum class SeenState : uint8_t { kUnknown = 0, kFree = 1, kOccupied = 2 };

/// Voxel (i, j, k) spans [min_corner_m + (i, j, k) * resolution_m, ... + resolution_m); voxels
/// are stored [k][j][i] (x fastest). Depth frames are integrated by walking each pixel's ray
/// (Amanatides & Woo 1987, "A fast voxel traversal algorithm for ray tracing").
class SeenSpace {
 public:
  /// nx * ny * nz voxels of `resolution_m` from `min_corner_m`. Rays free space up to
  /// `free_range_m`; an occupied voxel a ray crosses within `clear_range_m` of the camera without
  /// any hit of that frame in it is cleared (see `integrate`). An occupied voxel no frame has hit
  /// for `obstacle_memory_s` becomes unknown again (a person who walked on, out of the camera's
  /// view): never free until a ray crosses it, so nothing unseen is flown into. Throws
  /// std::invalid_argument for non-positive or non-finite sizes, or more than 64e6 voxels.
  SeenSpace(const Vec3& min_corner_m, int nx, int ny, int nz, double resolution_m,
            double free_range_m = 5.0, double clear_range_m = 1.5, double min_range_m = 0.2,
            double obstacle_memory_s = std::numeric_limits<double>::infinity());

  /// One depth frame at `t_s` (not earlier than the previous frame's) from the camera at
  /// `origin_m`: per pixel a direction (N x 3, any non-zero length), the range along it (N; NaN
  /// or inf without a return) and whether the return is a surface (`supported`, N; 0 for a lone
  /// speckle). Pass 1: every finite, supported return within `free_range_m` (the trusted reach)
  /// marks its voxel occupied (a hit). Pass 2: every ray frees the unknown voxels it enters from
  /// `min_range_m` on to half a voxel short of its return (to `free_range_m` without one, or beyond
  /// it), and an occupied voxel it enters within `clear_range_m` of the origin that holds no hit of
  /// this frame (a person who walked away; a thin rope is hit within that range). Rays are clipped
  /// to the grid.
  /// `frees` (N, optional): which rays walk free space (all when empty); every supported return
  /// is a hit either way, so a 1-pixel rope is kept while free space is walked on a coarser
  /// subset of the pixels.
  void integrate(double t_s, const Vec3& origin_m, const PointsRef& directions, const VecX& range_m,
                 const std::vector<uint8_t>& supported, const std::vector<uint8_t>& frees = {});
  /// Every voxel whose centre lies within `radius_m` of a row of `centres` (map frame) becomes
  /// free (the vehicle's own volume at takeoff), first seen free at `t_s` if it never was.
  void mark_free(const PointsRef& centres, double radius_m, double t_s);

  /// Per point: when its voxel was first seen free (+inf outside the grid or never).
  VecX first_free_s(const PointsRef& points) const;
  /// Per point: 1 when every voxel the sphere of `radius_m` around it touches is free now (its
  /// own voxel included; a voxel outside the grid is not): a vehicle within `radius_m` of the
  /// point is in space seen free.
  std::vector<uint8_t> seen_free(const PointsRef& points, double radius_m) const;
  /// Per point: distance to the nearest occupied voxel centre within `max_m` (+inf if none).
  VecX obstacle_distance(const PointsRef& points, double max_m) const;
  /// Centres of the occupied voxels (M x 3, map frame).
  Points occupied_centres() const;
  long free_count() const { return free_count_; }
  long occupied_count() const { return occupied_count_; }

  const Vec3& min_corner_m() const { return min_corner_m_; }
  const Vec3i& dims() const { return dims_; }
  double resolution_m() const { return resolution_m_; }
  double free_range_m() const { return free_range_m_; }
  double obstacle_memory_s() const { return obstacle_memory_s_; }
  double clear_range_m() const { return clear_range_m_; }
  /// Voxels a ray enters nearer than this (the camera's minimum range) are not marked free.
  double min_range_m() const { return min_range_m_; }
  /// Voxel state (kUnknown outside the grid) and its centre.
  SeenState state(const Vec3i& c) const {
    return contains(c) ? SeenState(states_[index(c)]) : SeenState::kUnknown;
  }
  Vec3i cell_of(const Vec3& p_m) const {
    return ((p_m - min_corner_m_) / resolution_m_).array().floor().cast<int>();
  }
  Vec3 centre_of(const Vec3i& c) const {
    return min_corner_m_ + (c.cast<double>().array() + 0.5).matrix() * resolution_m_;
  }
  bool contains(const Vec3i& c) const {
    return (c.array() >= 0).all() && (c.array() < dims_.array()).all();
  }

 private:
  size_t index(const Vec3i& c) const {
    return (size_t(c.z()) * size_t(dims_.y()) + size_t(c.y())) * size_t(dims_.x()) + size_t(c.x());
  }
  void set_free(size_t i, double t_s);
  void set_occupied(size_t i, double t_s);
  /// Occupied voxels whose last hit is older than the obstacle memory at `t_s` become unknown.
  void forget(double t_s);
  /// Calls visit(voxel index, entry parameter in metres) for every voxel the ray from `origin_m`
  /// along unit `direction` enters before `length_m`, inside the grid.
  template <typename Visit>
  void walk(const Vec3& origin_m, const Vec3& direction, double length_m, Visit&& visit) const;

  Vec3 min_corner_m_;
  Vec3i dims_;
  double resolution_m_, free_range_m_, clear_range_m_, min_range_m_, obstacle_memory_s_;
  std::vector<uint8_t> states_;
  std::unordered_map<size_t, double> last_hit_s_;    // occupied voxels: their newest hit
  std::deque<std::pair<size_t, double>> hit_queue_;  // hits in time order, for forget()
  std::vector<double> first_free_s_;
  long free_count_ = 0, occupied_count_ = 0;
  double last_t_s_ = -std::numeric_limits<double>::infinity();
};

}  // namespace dronument
