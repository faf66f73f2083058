// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/world/church.hpp"

#include <algorithm>
#include <vector>

#include "dronument/core/check.hpp"
#include "dronument/core/random.hpp"

namespace dronument {
namespace {

constexpr double kWall = 0.8;  // outer wall thickness

struct Opening {
  double s0, s1, z0, z1;  // span along the wall and height
};

class Builder {
 public:
  void box(const Vec3& min, const Vec3& max, const std::string& label) {
    prims.push_back(Primitive::make_box(min, max, label));
  }
  void cylinder_z(double x, double y, double r, double z0, double z1, const std::string& label) {
    prims.push_back(Primitive::make_cylinder({x, y, 0.0}, 2, r, z0, z1, label));
  }
  // A wall slab spanning [s0, s1] along axis `along` (0 x, 1 y), [c0, c1] across it and
  // [z0, z1] in height, cut by non-overlapping rectangular openings (doors, windows).
  void wall(int along, double s0, double s1, double c0, double c1, double z0, double z1,
            std::vector<Opening> openings, const std::string& label) {
    std::sort(openings.begin(), openings.end(),
              [](const Opening& a, const Opening& b) { return a.s0 < b.s0; });
    auto piece = [&](double a0, double a1, double h0, double h1) {
      if (a1 - a0 < 1e-6 || h1 - h0 < 1e-6) return;
      if (along == 0)
        box({a0, c0, h0}, {a1, c1, h1}, label);
      else
        box({c0, a0, h0}, {c1, a1, h1}, label);
    };
    double s = s0;
    const double mid = 0.5 * (c0 + c1);
    for (const auto& o : openings) {
      piece(s, o.s0, z0, z1);
      piece(o.s0, o.s1, z0, o.z0);
      piece(o.s0, o.s1, o.z1, z1);
      if (o.z0 > z0) {  // a window: a glass pane in the middle of the wall, invisible to lasers
        const Vec3 lo = along == 0 ? Vec3(o.s0, mid - 0.01, o.z0) : Vec3(mid - 0.01, o.s0, o.z0);
        const Vec3 hi = along == 0 ? Vec3(o.s1, mid + 0.01, o.z1) : Vec3(mid + 0.01, o.s1, o.z1);
        prims.push_back(Primitive::make_box(lo, hi, "glass").made_of(Material::kGlass));
      }
      s = o.s1;
    }
    piece(s, s1, z0, z1);
  }
  std::vector<Primitive> prims;
};

void add_pews(Builder& b, const ChurchParams& p, Rng& rng) {
  const double half = 0.5 * p.nave_width_m;
  const double pitch = rng.uniform(0.95, 1.05);
  const double x_first = p.choir_loft ? 6.5 : 3.5;
  const double x_last = p.nave_length_m - 3.5;
  for (double x = x_first; x + 0.5 <= x_last; x += pitch) {
    for (const double side : {-1.0, 1.0}) {
      if (rng.chance(0.04)) continue;  // a pew taken away
      const double y_in = side * 0.8, y_out = side * (half - 0.6);
      const double y0 = std::min(y_in, y_out), y1 = std::max(y_in, y_out);
      b.box({x, y0, 0.40}, {x + 0.42, y1, 0.47}, "pew");               // seat
      b.box({x + 0.42, y0, 0.40}, {x + 0.48, y1, 0.95}, "pew");        // back rest
      b.box({x - 0.02, y0, 0.0}, {x + 0.48, y0 + 0.06, 0.95}, "pew");  // end panels
      b.box({x - 0.02, y1 - 0.06, 0.0}, {x + 0.48, y1, 0.95}, "pew");
    }
  }
}

void add_shell(Builder& b, const ChurchParams& p) {
  const double L = p.nave_length_m, half = 0.5 * p.nave_width_m;
  const double W = half + p.aisle_width_m;  // half width inside the outer walls
  const double crown = p.nave_height_m + half;
  b.box({-kWall - 1.0, -W - kWall - 1.0, -0.3}, {L + half + kWall + 1.0, W + kWall + 1.0, 0.0},
        "floor");
  // West facade with the main door.
  b.wall(1, -W - kWall, W + kWall, -kWall, 0.0, 0.0, crown + 0.6, {{-1.3, 1.3, 0.0, 4.2}},
         "facade");
  // Outer side walls with a window per bay; a side door on the south (-y) wall.
  const double bay = L / p.bays;
  for (const double side : {-1.0, 1.0}) {
    std::vector<Opening> windows;
    for (int i = 0; i < p.bays; ++i) {
      const double xc = (i + 0.5) * bay;
      if (side < 0 && i == 1) {
        windows.push_back({xc - 0.8, xc + 0.8, 0.0, 3.0});
      } else {
        windows.push_back({xc - 0.7, xc + 0.7, 2.6, std::min(5.6, p.aisle_height_m - 0.6)});
      }
    }
    const double c0 = side > 0 ? W : -W - kWall;
    b.wall(0, -kWall, L + kWall, c0, c0 + kWall, 0.0, p.aisle_height_m + 0.5, windows, "wall");
    // Aisle ceiling, arcade beam over the pillars and clerestory wall with windows.
    const double a0 = side > 0 ? half : -W, a1 = side > 0 ? W : -half;
    b.box({0.0, a0, p.aisle_height_m}, {L, a1, p.aisle_height_m + 0.4}, "aisle ceiling");
    const double w0 = side > 0 ? half : -half - 0.6;
    b.box({0.0, w0, p.aisle_height_m - 1.2}, {L, w0 + 0.6, p.aisle_height_m}, "arcade");
    std::vector<Opening> clerestory;
    for (int i = 0; i < p.bays; ++i) {
      const double xc = (i + 0.5) * bay;
      clerestory.push_back({xc - 0.6, xc + 0.6, p.aisle_height_m + 0.8, p.nave_height_m - 0.5});
    }
    b.wall(0, 0.0, L, w0, w0 + 0.6, p.aisle_height_m, p.nave_height_m, clerestory, "clerestory");
    // East walls closing the aisles beside the apse.
    b.box({L, side > 0 ? half : -W - kWall, 0.0},
          {L + kWall, side > 0 ? W + kWall : -half, p.aisle_height_m + 0.5}, "wall");
  }
  // Barrel vault over the nave, apse wall and half dome.
  b.prims.push_back(
      Primitive::make_cylinder_shell({0.0, 0.0, p.nave_height_m}, 0, half, 0.5, -0.1, L, "vault")
          .clipped({Vec3::UnitZ(), p.nave_height_m}));
  b.prims.push_back(
      Primitive::make_cylinder_shell({L, 0.0, 0.0}, 2, half, kWall, 0.0, p.nave_height_m, "apse")
          .clipped({Vec3::UnitX(), L}));
  b.prims.push_back(Primitive::make_sphere_shell({L, 0.0, p.nave_height_m}, half, 0.5, "apse dome")
                        .clipped({Vec3::UnitZ(), p.nave_height_m})
                        .clipped({Vec3::UnitX(), L}));
}

void add_pillars(Builder& b, const ChurchParams& p, Rng& rng) {
  const double half = 0.5 * p.nave_width_m;
  const double bay = p.nave_length_m / p.bays;
  const double r = rng.uniform(0.40, 0.50);
  for (int i = 1; i < p.bays; ++i) {
    for (const double side : {-1.0, 1.0}) {
      const double x = i * bay, y = side * (half + 0.3);
      b.cylinder_z(x, y, r, 0.0, p.aisle_height_m - 1.2, "pillar");
      b.box({x - r - 0.15, y - r - 0.15, 0.0}, {x + r + 0.15, y + r + 0.15, 0.4}, "pillar base");
    }
  }
}

void add_sanctuary(Builder& b, const ChurchParams& p) {
  const double L = p.nave_length_m, half = 0.5 * p.nave_width_m;
  b.box({L - 1.5, -half + 0.6, 0.0}, {L + half - 0.3, half - 0.6, 0.45}, "altar steps");
  b.box({L + 1.2, -1.2, 0.45}, {L + 2.2, 1.2, 1.45}, "altar");
  b.box({L + half - 1.4, -1.6, 0.45}, {L + half - 1.1, 1.6, 4.8}, "retable");
}

void add_loft(Builder& b, const ChurchParams& p) {
  const double half = 0.5 * p.nave_width_m;
  b.box({0.0, -half, 4.0}, {4.5, half, 4.35}, "choir loft");
  b.box({4.3, -half, 4.35}, {4.5, half, 5.35}, "loft parapet");
  b.box({0.2, -2.0, 4.35}, {1.4, 2.0, 8.0}, "organ");
  for (const double y : {-2.5, 2.5}) b.cylinder_z(4.2, y, 0.22, 0.0, 4.0, "loft column");
}

void add_furnishings(Builder& b, const ChurchParams& p, Rng& rng) {
  const double L = p.nave_length_m, half = 0.5 * p.nave_width_m;
  const double W = half + p.aisle_width_m;
  const double bay = L / p.bays;
  // Pulpit against the second north pillar.
  const double xp = 2 * bay;
  b.cylinder_z(xp, half - 0.9, 0.15, 0.0, 1.8, "pulpit");
  b.cylinder_z(xp, half - 0.9, 0.6, 1.8, 2.9, "pulpit");
  // Chandeliers hanging on thin ropes from the vault.
  for (const double x : {L / 3.0, 2.0 * L / 3.0}) {
    b.cylinder_z(x, 0.0, 0.01, 6.0, p.nave_height_m + half, "chandelier rope");
    b.prims.back().made_of(Material::kThin);
    b.cylinder_z(x, 0.0, 0.6, 5.8, 6.0, "chandelier");
  }
  // Font by the entrance.
  b.cylinder_z(2.5, -half - 0.5 - 0.5 * p.aisle_width_m, 0.5, 0.0, 1.0, "font");
  // Seeded aisle furniture: confessionals along the outer walls, statues on pedestals.
  for (int i = 1; i < p.bays; ++i) {
    for (const double side : {-1.0, 1.0}) {
      const double xc = (i + 0.5) * bay;
      const double wall = side * W;
      if (rng.chance(0.35)) {
        const double y0 = side > 0 ? wall - 0.9 : wall, y1 = side > 0 ? wall : wall + 0.9;
        b.box({xc - 0.7, y0, 0.0}, {xc + 0.7, y1, 2.3}, "confessional");
      } else if (rng.chance(0.5)) {
        const double y = wall - side * rng.uniform(0.5, 1.0);
        const double x = xc + rng.uniform(-0.8, 0.8);
        b.box({x - 0.35, y - 0.35, 0.0}, {x + 0.35, y + 0.35, 1.2}, "pedestal");
        b.cylinder_z(x, y, 0.22, 1.2, 2.9, "statue");
      }
    }
  }
  // Seeded wall monuments (epitaphs) on the aisle walls between the windows, and a side altar
  // at the east end of the north aisle: what makes one side of a real church unlike the other.
  for (const double side : {-1.0, 1.0}) {
    for (int i = 1; i < p.bays; ++i) {
      if (!rng.chance(0.8)) continue;
      const double x = i * bay + rng.uniform(-0.3, 0.3), w = rng.uniform(0.35, 0.6);
      const double z0 = rng.uniform(1.2, 3.0), z1 = z0 + rng.uniform(1.0, 2.5),
                   depth = rng.uniform(0.15, 0.45);
      const double y0 = side > 0 ? W - depth : -W, y1 = side > 0 ? W : -W + depth;
      b.box({x - w, y0, z0}, {x + w, y1, std::min(z1, p.aisle_height_m - 0.3)}, "epitaph");
    }
  }
  // Plaques (stations of the cross, memorials) on some pillars, facing the aisles or the nave.
  for (int i = 1; i < p.bays; ++i) {
    for (const double side : {-1.0, 1.0}) {
      if (!rng.chance(0.5)) continue;
      const double x = i * bay,
                   face = rng.chance(0.5) ? 1.0 : -1.0;  // towards the aisle or the nave
      const double y = side * (half + 0.3) + face * side * 0.5, z0 = rng.uniform(1.5, 3.5);
      b.box({x - 0.3, std::min(y, y + face * side * 0.12), z0},
            {x + 0.3, std::max(y, y + face * side * 0.12), z0 + 0.8}, "plaque");
    }
  }
  b.box({L - 1.2, half + 0.6, 0.0}, {L - 0.2, W - 0.4, 1.1}, "side altar");
  b.box({L - 0.5, half + 0.9, 1.1}, {L - 0.2, W - 0.7, 3.4}, "side altar retable");
}

}  // namespace

World make_church(const ChurchParams& p) {
  require(p.nave_length_m >= 12.0 && p.nave_length_m <= 200.0,
          "nave_length_m must lie in [12, 200] m");
  require(p.nave_width_m >= 5.0 && p.nave_width_m <= 40.0, "nave_width_m must lie in [5, 40] m");
  require(p.aisle_width_m >= 2.0 && p.aisle_width_m <= 20.0, "aisle_width_m must lie in [2, 20] m");
  require(p.aisle_height_m >= 4.0, "aisle_height_m must be at least 4 m");
  require(p.nave_height_m >= p.aisle_height_m + 2.0,
          "nave_height_m must exceed aisle_height_m by 2 m or more");
  require(p.bays >= 2 && p.bays <= 40, "bays must lie in [2, 40]");
  require(p.nave_length_m / p.bays >= 2.5,
          "bays are too narrow: nave_length_m / bays must be >= 2.5 m");
  Rng rng(p.seed);
  Builder b;
  add_shell(b, p);
  add_pillars(b, p, rng);
  add_sanctuary(b, p);
  if (p.choir_loft) add_loft(b, p);
  add_pews(b, p, rng);
  add_furnishings(b, p, rng);
  return World(std::move(b.prims), "church");
}

}  // namespace dronument
