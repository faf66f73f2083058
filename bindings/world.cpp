// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/world/world.hpp"
#include "common.hpp"
#include "dronument/world/church.hpp"
#include "dronument/world/voxel_world.hpp"

namespace dronument::bindings {

void define_world(py::module_& m) {
  using Kind = Primitive::Kind;
  py::enum_<Kind>(m, "PrimitiveKind")
      .value("BOX", Kind::kBox)
      .value("CYLINDER", Kind::kCylinder)
      .value("CYLINDER_SHELL", Kind::kCylinderShell)
      .value("SPHERE_SHELL", Kind::kSphereShell);

  py::enum_<Material>(m, "Material")
      .value("SOLID", Material::kSolid)
      .value("GLASS", Material::kGlass)
      .value("THIN", Material::kThin);

  py::class_<HalfSpace>(m, "HalfSpace")
      .def(py::init([](const Vec3& n, double offset) {
             return HalfSpace{n, offset};
           }),
           py::arg("normal"), py::arg("offset"))
      .def_readonly("normal", &HalfSpace::normal)
      .def_readonly("offset", &HalfSpace::offset);

  py::class_<Primitive>(m, "Primitive")
      .def_static("box", &Primitive::make_box, py::arg("min_m"), py::arg("max_m"),
                  py::arg("label") = "")
      .def_static("cylinder", &Primitive::make_cylinder, py::arg("center_m"), py::arg("axis"),
                  py::arg("radius_m"), py::arg("lo_m"), py::arg("hi_m"), py::arg("label") = "")
      .def_static("cylinder_shell", &Primitive::make_cylinder_shell, py::arg("center_m"),
                  py::arg("axis"), py::arg("radius_m"), py::arg("thickness_m"), py::arg("lo_m"),
                  py::arg("hi_m"), py::arg("label") = "")
      .def_static("sphere_shell", &Primitive::make_sphere_shell, py::arg("center_m"),
                  py::arg("radius_m"), py::arg("thickness_m"), py::arg("label") = "")
      .def(
          "clipped", [](Primitive p, const HalfSpace& h) { return p.clipped(h); },
          py::arg("half_space"))
      .def_readonly("kind", &Primitive::kind)
      .def_readonly("label", &Primitive::label)
      .def_readonly("material", &Primitive::material)
      .def(
          "made_of", [](Primitive p, Material m) { return p.made_of(m); }, py::arg("material"))
      .def(
          "moved",
          [](Primitive p, const Vec3& offset) {
            p.box.min += offset;
            p.box.max += offset;
            p.center += offset;
            if (p.axis >= 0 && p.kind != Primitive::Kind::kBox) {
              p.lo += offset[p.axis];
              p.hi += offset[p.axis];
            }
            for (auto& c : p.clip) {
              if (c.offset > -1e299) c.offset += c.normal.dot(offset);
            }
            return p;
          },
          py::arg("offset_m"), "The same solid translated by offset_m")
      .def("bounds", [](const Primitive& p) { return to_tuple(p.bounds()); });

  py::class_<World>(m, "World")
      .def(py::init<std::vector<Primitive>, std::string>(), py::arg("primitives"),
           py::arg("name") = "world")
      .def_property_readonly("name", &World::name)
      .def_property_readonly("primitives", &World::primitives)
      .def("bounds", [](const World& w) { return to_tuple(w.bounds()); })
      .def(
          "cast_rays",
          [](const World& w, const PointsRef& o, const PointsRef& d, double r, uint8_t pass) {
            RayHits hits;
            {
              py::gil_scoped_release unlocked;
              hits = w.cast_rays(o, d, r, pass);
            }
            return to_tuple(std::move(hits));
          },
          py::arg("origins_m"), py::arg("directions"), py::arg("max_range_m"),
          py::arg("pass_materials") = material_bit(Material::kGlass))
      .def("contains", &World::contains, py::arg("p_map"), py::call_guard<py::gil_scoped_release>())
      .def("voxelize", &World::voxelize, py::arg("resolution_m"),
           py::call_guard<py::gil_scoped_release>());

  m.def("make_church", &make_church, py::arg("params"), py::call_guard<py::gil_scoped_release>());
  m.def("voxel_world", &voxel_world, py::arg("map"), py::arg("name"),
        py::call_guard<py::gil_scoped_release>());
}

}  // namespace dronument::bindings
