// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/world/primitive.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "dronument/core/check.hpp"

namespace dronument {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// A range [lo, hi] of the ray parameter; empty when lo > hi.
struct Interval {
  double lo, hi;
  static Interval all() { return {-kInf, kInf}; }
  static Interval none() { return {kInf, -kInf}; }
  bool empty() const { return lo > hi; }
  Interval operator&(const Interval& other) const {
    return {std::max(lo, other.lo), std::min(hi, other.hi)};
  }
};

// Parameters at which o + t d lies in [lo, hi] along one axis.
Interval slab(double o, double d, double lo, double hi) {
  if (d == 0.0) return o >= lo && o <= hi ? Interval::all() : Interval::none();
  const double inv = 1.0 / d;
  const double t0 = (lo - o) * inv, t1 = (hi - o) * inv;
  return t0 < t1 ? Interval{t0, t1} : Interval{t1, t0};
}

// Parameters at which |P(oc + t d)| <= r, where P drops the component along `axis` (axis < 0:
// nothing is dropped, a ball).
Interval quadric(Vec3 oc, Vec3 d, int axis, double r) {
  if (axis >= 0) {
    oc[axis] = 0.0;
    d[axis] = 0.0;
  }
  const double a = d.squaredNorm();
  const double c = oc.squaredNorm() - r * r;
  if (a < 1e-24) return c <= 0.0 ? Interval::all() : Interval::none();
  const double b = oc.dot(d);
  const double disc = b * b - a * c;
  if (disc < 0.0) return Interval::none();
  const double s = std::sqrt(disc);
  return {(-b - s) / a, (-b + s) / a};
}

// Parameters at which normal . (o + t d) >= offset.
Interval half_space(const Vec3& normal, double offset, const Vec3& o, const Vec3& d) {
  const double nd = normal.dot(d), gap = offset - normal.dot(o);
  if (std::abs(nd) < 1e-15) return gap <= 0.0 ? Interval::all() : Interval::none();
  const double t = gap / nd;
  return nd > 0.0 ? Interval{t, kInf} : Interval{-kInf, t};
}

double radial_distance(const Vec3& p, const Vec3& center, int axis) {
  Vec3 v = p - center;
  if (axis >= 0) v[axis] = 0.0;
  return v.norm();
}

}  // namespace

Primitive Primitive::make_box(const Vec3& min, const Vec3& max, std::string label) {
  require((max.array() > min.array()).all(), "a box needs max > min on every axis (" + label + ")");
  Primitive p;
  p.kind = Kind::kBox;
  p.box = {min, max};
  p.label = std::move(label);
  return p;
}

Primitive Primitive::make_cylinder(const Vec3& center, int axis, double radius, double lo,
                                   double hi, std::string label) {
  require(axis >= 0 && axis <= 2, "cylinder axis must be 0 (x), 1 (y) or 2 (z)");
  require_positive(radius, "cylinder radius");
  require(hi > lo, "a cylinder needs hi > lo (" + label + ")");
  Primitive p;
  p.kind = Kind::kCylinder;
  p.center = center;
  p.axis = axis;
  p.radius = radius;
  p.lo = lo;
  p.hi = hi;
  p.label = std::move(label);
  return p;
}

Primitive Primitive::make_cylinder_shell(const Vec3& center, int axis, double radius,
                                         double thickness, double lo, double hi,
                                         std::string label) {
  Primitive p = make_cylinder(center, axis, radius, lo, hi, std::move(label));
  require_positive(thickness, "shell thickness");
  p.kind = Kind::kCylinderShell;
  p.thickness = thickness;
  return p;
}

Primitive Primitive::make_sphere_shell(const Vec3& center, double radius, double thickness,
                                       std::string label) {
  require_positive(radius, "sphere radius");
  require_positive(thickness, "shell thickness");
  Primitive p;
  p.kind = Kind::kSphereShell;
  p.center = center;
  p.axis = -1;
  p.radius = radius;
  p.thickness = thickness;
  p.label = std::move(label);
  return p;
}

Primitive& Primitive::clipped(const HalfSpace& h) {
  for (auto& c : clip) {
    if (c.offset <= -1e299) {
      c = h;
      c.normal.normalize();
      c.offset = h.offset / h.normal.norm();
      return *this;
    }
  }
  throw std::invalid_argument("a primitive takes at most two clipping half-spaces");
}

bool Primitive::contains(const Vec3& p) const {
  for (const auto& c : clip) {
    if (!c.contains(p)) return false;
  }
  switch (kind) {
    case Kind::kBox:
      return (p.array() >= box.min.array()).all() && (p.array() <= box.max.array()).all();
    case Kind::kCylinder:
      return p[axis] >= lo && p[axis] <= hi && radial_distance(p, center, axis) <= radius;
    case Kind::kCylinderShell: {
      if (p[axis] < lo || p[axis] > hi) return false;
      const double r = radial_distance(p, center, axis);
      return r >= radius && r <= radius + thickness;
    }
    case Kind::kSphereShell: {
      const double r = (p - center).norm();
      return r >= radius && r <= radius + thickness;
    }
  }
  return false;
}

double Primitive::intersect(const Vec3& o, const Vec3& d, double t_max) const {
  // Every kind is a convex solid (an intersection of slabs, quadric interiors and half-spaces,
  // each an interval of the ray parameter) or, for shells, such a solid minus a quadric's
  // interior. The entry is the start of the first non-empty piece within [0, t_max].
  Interval solid = Interval::all();
  switch (kind) {
    case Kind::kBox:
      for (int a = 0; a < 3; ++a) solid = solid & slab(o[a], d[a], box.min[a], box.max[a]);
      break;
    case Kind::kCylinder:
      solid = quadric(o - center, d, axis, radius) & slab(o[axis], d[axis], lo, hi);
      break;
    case Kind::kCylinderShell:
      solid = quadric(o - center, d, axis, radius + thickness) & slab(o[axis], d[axis], lo, hi);
      break;
    case Kind::kSphereShell:
      solid = quadric(o - center, d, -1, radius + thickness);
      break;
  }
  for (const auto& c : clip) {
    if (c.offset > -1e299) solid = solid & half_space(c.normal, c.offset, o, d);
  }
  solid = solid & Interval{0.0, t_max};
  if (solid.empty()) return kInf;
  if (kind == Kind::kBox || kind == Kind::kCylinder) return solid.lo;
  // Shells: remove the open interior of the inner surface.
  const Interval inner = quadric(o - center, d, kind == Kind::kSphereShell ? -1 : axis, radius);
  if (inner.empty() || inner.hi <= solid.lo || inner.lo >= solid.hi) return solid.lo;
  if (inner.lo > solid.lo) return solid.lo;  // enters the shell before the hollow
  if (inner.hi < solid.hi) return inner.hi;  // leaves the hollow into the shell
  return kInf;
}

bool Primitive::touches(const Aabb& cell) const {
  if (kind == Kind::kBox && clip[0].offset <= -1e299) {
    // Open intervals: a face lying on a voxel boundary marks only the voxel behind it.
    return (cell.min.array() < box.max.array()).all() && (cell.max.array() > box.min.array()).all();
  }
  const Vec3 half = 0.499 * cell.size();  // samples just inside the voxel
  const Vec3 c = cell.center();
  if (kind != Kind::kBox) {  // quick reject on the radial distance
    const double r = radial_distance(c, center, axis);
    const double reach = half.norm();
    const double outer = radius + (kind == Kind::kCylinder ? 0.0 : thickness);
    const double inner = kind == Kind::kCylinder ? 0.0 : radius;
    if (r - reach > outer || r + reach < inner) return false;
  }
  for (int k = -1; k <= 1; ++k)
    for (int j = -1; j <= 1; ++j)
      for (int i = -1; i <= 1; ++i) {
        if (contains(c + Vec3(i * half.x(), j * half.y(), k * half.z()))) return true;
      }
  return false;
}

Aabb Primitive::bounds() const {
  switch (kind) {
    case Kind::kBox:
      return box;
    case Kind::kSphereShell: {
      const Vec3 r = Vec3::Constant(radius + thickness);
      return {center - r, center + r};
    }
    default: {
      const double r = radius + (kind == Kind::kCylinderShell ? thickness : 0.0);
      Aabb b{center - Vec3::Constant(r), center + Vec3::Constant(r)};
      b.min[axis] = lo;
      b.max[axis] = hi;
      return b;
    }
  }
}

}  // namespace dronument
