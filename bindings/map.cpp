// SPDX-License-Identifier: BSD-3-Clause
#include "common.hpp"
#include "dronument/map/occupancy_map.hpp"

namespace dronument::bindings {

void define_map(py::module_& m) {
  using Map = OccupancyMap;
  const auto release = py::call_guard<py::gil_scoped_release>();
  py::class_<Map>(m, "OccupancyMap")
      .def(py::init<double>(), py::arg("resolution_m"))
      .def_static("load", &Map::load, py::arg("path"), release)
      .def("save", &Map::save, py::arg("path"), release)
      .def("insert_occupied", &Map::insert_occupied, py::arg("p_map"), release)
      .def("insert_free", &Map::insert_free, py::arg("p_map"), release)
      .def("insert_scan", &Map::insert_scan, py::arg("origin_m"), py::arg("p_map"),
           py::arg("max_range_m"), release)
      .def_property_readonly("resolution_m", &Map::resolution_m)
      .def("bounds", [](const Map& map) { return to_tuple(map.bounds()); })
      .def("occupied_bounds", [](const Map& map) { return to_tuple(map.occupied_bounds()); })
      .def_property_readonly("num_leaves", &Map::num_leaves)
      .def_property_readonly("num_occupied_leaves", &Map::num_occupied_leaves)
      .def("occupied_voxel_centers", &Map::occupied_voxel_centers, release)
      .def("occupancy", &Map::occupancy, py::arg("p_map"), release)
      .def(
          "cast_rays_octomap",
          [](const Map& map, const PointsRef& o, const PointsRef& d, double r) {
            RayHits hits;
            {
              py::gil_scoped_release unlocked;
              hits = map.cast_rays_octomap(o, d, r);
            }
            return to_tuple(std::move(hits));
          },
          py::arg("origins_m"), py::arg("directions"), py::arg("max_range_m"))
      .def(
          "cast_rays",
          [](const Map& map, const PointsRef& o, const PointsRef& d, double r) {
            RayHits hits;
            {
              py::gil_scoped_release unlocked;
              hits = map.cast_rays(o, d, r);
            }
            return to_tuple(std::move(hits));
          },
          py::arg("origins_m"), py::arg("directions"), py::arg("max_range_m"))
      .def(
          "prepare_fast_queries", [](const Map& map) { map.ray_caster(); }, release)
      .def(
          "grid_states",
          [](const Map& map) {
            const VoxelGrid& g = map.grid();
            py::array_t<uint8_t> states({g.dims().z(), g.dims().y(), g.dims().x()});
            std::copy(g.states().begin(), g.states().end(), states.mutable_data());
            return py::make_tuple(states, g.origin_m());
          },
          "Dense voxel states (0 unknown, 1 free, 2 occupied) indexed [z, y, x] and the grid's "
          "min corner in metres")
      .def(
          "distance_field",
          [](const Map& map) {
            const DistanceField& f = map.distance_field();
            py::array_t<float> out({f.dims().z(), f.dims().y(), f.dims().x()});
            std::copy(f.distances_m().begin(), f.distances_m().end(), out.mutable_data());
            return py::make_tuple(out, f.origin_m());
          },
          "Distance to the nearest occupied voxel in metres, indexed [z, y, x], and the min "
          "corner");
}

}  // namespace dronument::bindings
