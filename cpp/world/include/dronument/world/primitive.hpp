// SPDX-License-Identifier: BSD-3-Clause
// Analytic solids that make up a simulated world: boxes, cylinders and clipped shells.
#pragma once

#include <array>
#include <string>

#include "dronument/core/types.hpp"

namespace dronument {

/// A half-space {p : normal . p >= offset}.
struct HalfSpace {
  Vec3 normal = Vec3::UnitZ();
  double offset = -1e300;
  bool contains(const Vec3& p) const { return normal.dot(p) >= offset; }
};

/// How sensors see a solid: glass passes laser beams (no return); thin objects (ropes, cables)
/// are missed by the 2-D lidar but seen by the depth camera and rangefinders.
enum class Material : uint8_t { kSolid = 0, kGlass = 1, kThin = 2 };

/// Bit of a material in a mask of materials a ray passes through.
constexpr uint8_t material_bit(Material m) {
  return uint8_t(1u << uint8_t(m));
}

/// One solid of a world, in the world frame (metres).
/// - kBox: the axis-aligned box `box`.
/// - kCylinder: solid cylinder around an axis parallel to coordinate axis `axis` (0 x, 1 y, 2 z)
///   through `center`, radius `radius`, spanning [lo, hi] along the axis.
/// - kCylinderShell: the tube radius <= r <= radius + thickness around that axis, [lo, hi].
/// - kSphereShell: radius <= |p - center| <= radius + thickness.
/// Every kind is intersected with up to two half-spaces `clip` (a vault: z >= spring line).
struct Primitive {
  enum class Kind { kBox, kCylinder, kCylinderShell, kSphereShell };
  Kind kind = Kind::kBox;
  Aabb box;
  Vec3 center = Vec3::Zero();
  int axis = 2;
  double radius = 0.0;
  double thickness = 0.0;
  double lo = 0.0;
  double hi = 0.0;
  std::array<HalfSpace, 2> clip{};
  std::string label;
  Material material = Material::kSolid;

  static Primitive make_box(const Vec3& min, const Vec3& max, std::string label = "");
  static Primitive make_cylinder(const Vec3& center, int axis, double radius, double lo, double hi,
                                 std::string label = "");
  static Primitive make_cylinder_shell(const Vec3& center, int axis, double radius,
                                       double thickness, double lo, double hi,
                                       std::string label = "");
  static Primitive make_sphere_shell(const Vec3& center, double radius, double thickness,
                                     std::string label = "");
  Primitive& clipped(const HalfSpace& h);
  Primitive& made_of(Material m) {
    material = m;
    return *this;
  }

  /// Whether `p` lies inside the solid (boundary included).
  bool contains(const Vec3& p) const;
  /// Smallest t in [0, t_max] at which the ray o + t d (unit d) is inside the solid, or +inf.
  double intersect(const Vec3& o, const Vec3& d, double t_max) const;
  /// Whether the solid touches the axis-aligned voxel `cell` (sampled test, 27 points).
  bool touches(const Aabb& cell) const;
  /// Tight bounds (before clipping), by which the uniform grid (PrimitiveGrid) lists the solid.
  Aabb bounds() const;
};

}  // namespace dronument
