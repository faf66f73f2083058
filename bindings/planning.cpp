// SPDX-License-Identifier: BSD-3-Clause
#include <array>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "common.hpp"
#include "dronument/planning/grid_planner.hpp"
#include "dronument/planning/seen_space.hpp"

namespace dronument::bindings {

namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::string shape_text(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t k = 0; k < a.ndim(); ++k) s += (k ? ", " : "") + std::to_string(a.shape(k));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

DoubleArray doubles(const py::handle& obj, const std::string& name) {
  DoubleArray a = DoubleArray::ensure(obj);  // null when not convertible
  if (!a) throw std::invalid_argument(name + " must be an array of numbers");
  return a;
}

// An N x 3 array of numbers as row-major doubles (a copy only when the dtype or layout needs
// one).
DoubleArray points_arg(const py::handle& obj, const std::string& name) {
  DoubleArray a = doubles(obj, name);
  if (a.ndim() != 2 || a.shape(1) != 3)
    throw std::invalid_argument(name + " must be an N x 3 array, got shape " + shape_text(a));
  return a;
}

Eigen::Map<const Points> as_points(const DoubleArray& a) {
  return Eigen::Map<const Points>(a.data(), Eigen::Index(a.shape(0)), 3);
}

Vec3 vec3_arg(const py::handle& obj, const std::string& name) {
  DoubleArray a = doubles(obj, name);
  if (a.ndim() != 1 || a.shape(0) != 3)
    throw std::invalid_argument(name + " must be 3 numbers (x, y, z), got shape " + shape_text(a));
  return Vec3(a.data()[0], a.data()[1], a.data()[2]);
}

VecX vector_arg(const py::handle& obj, const std::string& name) {
  DoubleArray a = doubles(obj, name);
  if (a.ndim() != 1)
    throw std::invalid_argument(name + " must be a 1-D array, got shape " + shape_text(a));
  return Eigen::Map<const VecX>(a.data(), Eigen::Index(a.shape(0)));
}

std::vector<uint8_t> flags_arg(const py::handle& obj, const std::string& name) {
  py::array a = py::array::ensure(obj);
  if (!a) throw std::invalid_argument(name + " must be a 1-D array of flags");
  if (a.ndim() != 1)
    throw std::invalid_argument(name + " must be a 1-D array of flags, got shape " + shape_text(a));
  const char kind = a.dtype().kind();
  if (kind != 'b' && kind != 'i' && kind != 'u')
    throw std::invalid_argument(name + " must hold booleans or integers");
  auto flags = py::array_t<uint8_t, py::array::c_style | py::array::forcecast>::ensure(
      a.attr("astype")("bool"));
  return std::vector<uint8_t>(flags.data(), flags.data() + flags.size());
}

py::array_t<bool> bool_array(const std::vector<uint8_t>& flags) {
  py::array_t<bool> out(py::ssize_t(flags.size()));
  bool* data = out.mutable_data();
  for (size_t k = 0; k < flags.size(); ++k) data[k] = flags[k] != 0;
  return out;
}

// A 3-D C-contiguous uint8 array [z, y, x]: its shape as (nx, ny, nz).
std::array<int, 3> grid_arg(const py::handle& obj) {
  if (!py::isinstance<py::array>(obj))
    throw std::invalid_argument("traversable must be a numpy array (uint8, [z, y, x])");
  const py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().is(py::dtype::of<uint8_t>()))
    throw std::invalid_argument("traversable must have dtype uint8, got " +
                                std::string(py::str(a.dtype())) + " (use .astype(np.uint8))");
  if (a.ndim() != 3)
    throw std::invalid_argument("traversable must be 3-D [z, y, x], got shape " + shape_text(a));
  if (!(a.flags() & py::array::c_style))
    throw std::invalid_argument("traversable must be C-contiguous (np.ascontiguousarray)");
  return {int(a.shape(2)), int(a.shape(1)), int(a.shape(0))};
}

}  // namespace

void define_planning(py::module_& m) {
  py::class_<SeenSpace>(m, "SeenSpace")
      .def(py::init([](const py::object& min_corner_m, std::array<int, 3> shape_xyz,
                       double resolution_m, double free_range_m, double clear_range_m,
                       double min_range_m, double obstacle_memory_s) {
             const Vec3 lo = vec3_arg(min_corner_m, "min_corner_m");
             return std::make_unique<SeenSpace>(lo, shape_xyz[0], shape_xyz[1], shape_xyz[2],
                                                resolution_m, free_range_m, clear_range_m,
                                                min_range_m, obstacle_memory_s);
           }),
           py::arg("min_corner_m"), py::arg("shape_xyz"), py::arg("resolution_m"),
           py::arg("free_range_m") = 5.0, py::arg("clear_range_m") = 1.5,
           py::arg("min_range_m") = 0.2,
           py::arg("obstacle_memory_s") = std::numeric_limits<double>::infinity())
      .def(
          "integrate",
          [](SeenSpace& s, double t_s, const py::object& origin_m, const py::object& directions,
             const py::object& range_m, const py::object& supported, const py::object& frees) {
            const Vec3 o = vec3_arg(origin_m, "origin_m");
            const DoubleArray d = points_arg(directions, "directions");
            const VecX r = vector_arg(range_m, "range_m");
            const std::vector<uint8_t> f = flags_arg(supported, "supported");
            const std::vector<uint8_t> w =
                frees.is_none() ? std::vector<uint8_t>{} : flags_arg(frees, "frees");
            const auto rays = as_points(d);
            py::gil_scoped_release unlocked;
            s.integrate(t_s, o, rays, r, f, w);
          },
          py::arg("t_s"), py::arg("origin_m"), py::arg("directions"), py::arg("range_m"),
          py::arg("supported"), py::arg("frees") = py::none(),
          "One depth frame: rays (N x 3, map frame), ranges along them (N, NaN: no return) and "
          "whether each return is a surface (N)")
      .def(
          "mark_free",
          [](SeenSpace& s, const py::object& centres, double radius_m, double t_s) {
            const DoubleArray c = points_arg(centres, "centres");
            const auto p = as_points(c);
            py::gil_scoped_release unlocked;
            s.mark_free(p, radius_m, t_s);
          },
          py::arg("centres"), py::arg("radius_m"), py::arg("t_s"))
      .def(
          "first_free_s",
          [](const SeenSpace& s, const py::object& points) {
            const DoubleArray p = points_arg(points, "points");
            return s.first_free_s(as_points(p));
          },
          py::arg("points"))
      .def(
          "seen_free",
          [](const SeenSpace& s, const py::object& points, double radius_m) {
            const DoubleArray p = points_arg(points, "points");
            return bool_array(s.seen_free(as_points(p), radius_m));
          },
          py::arg("points"), py::arg("radius_m"))
      .def(
          "obstacle_distance",
          [](const SeenSpace& s, const py::object& points, double max_m) {
            const DoubleArray p = points_arg(points, "points");
            const auto q = as_points(p);
            VecX d;
            {
              py::gil_scoped_release unlocked;
              d = s.obstacle_distance(q, max_m);
            }
            return d;
          },
          py::arg("points"), py::arg("max_m"))
      .def("occupied_centres", &SeenSpace::occupied_centres)
      .def_property_readonly("free_count", &SeenSpace::free_count)
      .def_property_readonly("occupied_count", &SeenSpace::occupied_count)
      .def_property_readonly("resolution_m", &SeenSpace::resolution_m)
      .def_property_readonly("free_range_m", &SeenSpace::free_range_m)
      .def_property_readonly("clear_range_m", &SeenSpace::clear_range_m)
      .def_property_readonly("min_corner_m",
                             [](const SeenSpace& s) { return Vec3(s.min_corner_m()); })
      .def_property_readonly("shape_xyz", [](const SeenSpace& s) {
        return py::make_tuple(s.dims().x(), s.dims().y(), s.dims().z());
      });

  m.def(
      "plan_path",
      [](const py::object& traversable, const py::object& min_corner_m, double resolution_m,
         const py::object& start_m, const py::object& goal_m, double max_elevation_rad,
         double snap_radius_m, const py::object& blocked, double blocked_radius_m,
         long max_expansions) {
        const std::array<int, 3> n = grid_arg(traversable);
        const py::array grid = py::reinterpret_borrow<py::array>(traversable);
        GridPathParams params;
        params.max_elevation_rad = max_elevation_rad;
        params.snap_radius_m = snap_radius_m;
        if (!blocked.is_none()) params.blocked = as_points(points_arg(blocked, "blocked"));
        params.blocked_radius_m = blocked_radius_m;
        params.max_expansions = max_expansions;
        const Vec3 lo = vec3_arg(min_corner_m, "min_corner_m");
        const Vec3 start = vec3_arg(start_m, "start_m"), goal = vec3_arg(goal_m, "goal_m");
        const auto* cells = static_cast<const uint8_t*>(grid.data());
        Points path;
        {
          py::gil_scoped_release unlocked;
          path = plan_path(cells, n[0], n[1], n[2], lo, resolution_m, start, goal, params);
        }
        return path;
      },
      py::arg("traversable"), py::arg("min_corner_m"), py::arg("resolution_m"), py::arg("start_m"),
      py::arg("goal_m"), py::arg("max_elevation_rad") = GridPathParams{}.max_elevation_rad,
      py::arg("snap_radius_m") = 1.0, py::arg("blocked") = py::none(),
      py::arg("blocked_radius_m") = 0.0, py::arg("max_expansions") = 5000000,
      "Waypoints (K x 3: the raw start, ..., the raw goal) of an A* path through `traversable` "
      "(uint8 [z, y, x], non-zero: the vehicle's centre may be there) within the elevation "
      "limit, shortcut; 0 x 3 when there is none");
  m.def(
      "segment_traversable",
      [](const py::object& traversable, const py::object& min_corner_m, double resolution_m,
         const py::object& a, const py::object& b, double max_elevation_rad) {
        const std::array<int, 3> n = grid_arg(traversable);
        const py::array grid = py::reinterpret_borrow<py::array>(traversable);
        return segment_traversable(static_cast<const uint8_t*>(grid.data()), n[0], n[1], n[2],
                                   vec3_arg(min_corner_m, "min_corner_m"), resolution_m,
                                   vec3_arg(a, "a"), vec3_arg(b, "b"), max_elevation_rad);
      },
      py::arg("traversable"), py::arg("min_corner_m"), py::arg("resolution_m"), py::arg("a"),
      py::arg("b"), py::arg("max_elevation_rad") = GridPathParams{}.max_elevation_rad,
      "Whether the straight segment a -> b lies in traversable cells (sampled every "
      "resolution / 2) within the elevation limit (ignored when negative)");
}

}  // namespace dronument::bindings
