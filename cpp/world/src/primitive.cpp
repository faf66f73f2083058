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

// Appends the roots in [0, t_max] of |P(o + t d)|^2 = r^2, where P drops the component along
// `axis` (axis < 0: nothing is dropped, i.e. a sphere).
void quadric_roots(const Vec3& o, const Vec3& d, int axis, double r, double t_max, double* out, int& n) {
  Vec3 oo = o, dd = d;
  if (axis >= 0) {
    oo[axis] = 0.0;
    dd[axis] = 0.0;
  }
  const double a = dd.squaredNorm();
  if (a < 1e-18) return;
  const double b = oo.dot(dd);
  const double c = oo.squaredNorm() - r * r;
  const double disc = b * b - a * c;
  if (disc < 0.0) return;
  const double s = std::sqrt(disc);
  for (double t : {(-b - s) / a, (-b + s) / a}) {
    if (t >= 0.0 && t <= t_max) out[n++] = t;
  }
}

void plane_root(const Vec3& o, const Vec3& d, const Vec3& normal, double offset, double t_max, double* out,
                int& n) {
  const double nd = normal.dot(d);
  if (std::abs(nd) < 1e-15) return;
  const double t = (offset - normal.dot(o)) / nd;
  if (t >= 0.0 && t <= t_max) out[n++] = t;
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

Primitive Primitive::make_cylinder(const Vec3& center, int axis, double radius, double lo, double hi,
                                   std::string label) {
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

Primitive Primitive::make_cylinder_shell(const Vec3& center, int axis, double radius, double thickness,
                                         double lo, double hi, std::string label) {
  Primitive p = make_cylinder(center, axis, radius, lo, hi, std::move(label));
  require_positive(thickness, "shell thickness");
  p.kind = Kind::kCylinderShell;
  p.thickness = thickness;
  return p;
}

Primitive Primitive::make_sphere_shell(const Vec3& center, double radius, double thickness, std::string label) {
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
  // Candidate boundary crossings, then the first gap between them whose midpoint is inside.
  double t[16];
  int n = 0;
  t[n++] = 0.0;
  if (kind == Kind::kBox) {
    for (int a = 0; a < 3; ++a) {
      plane_root(o, d, Vec3::Unit(a), box.min[a], t_max, t, n);
      plane_root(o, d, Vec3::Unit(a), box.max[a], t_max, t, n);
    }
  } else {
    const Vec3 oc = o - center;
    quadric_roots(oc, d, axis, radius, t_max, t, n);
    if (kind != Kind::kCylinder) quadric_roots(oc, d, axis, radius + thickness, t_max, t, n);
    if (axis >= 0) {
      plane_root(o, d, Vec3::Unit(axis), lo, t_max, t, n);
      plane_root(o, d, Vec3::Unit(axis), hi, t_max, t, n);
    }
  }
  for (const auto& c : clip) {
    if (c.offset > -1e299) plane_root(o, d, c.normal, c.offset, t_max, t, n);
  }
  std::sort(t, t + n);
  if (contains(o)) return 0.0;
  for (int i = 0; i < n; ++i) {
    const double t_end = i + 1 < n ? t[i + 1] : t_max;
    if (t_end - t[i] < 1e-12) continue;
    if (contains(o + (0.5 * (t[i] + t_end)) * d)) return t[i];
  }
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
