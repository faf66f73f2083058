// SPDX-License-Identifier: BSD-3-Clause
// Shared helpers of the binding files.
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "dronument/core/types.hpp"

namespace dronument::bindings {

namespace py = pybind11;

/// (range_m, hit_map) as a tuple of NumPy arrays.
inline py::tuple to_tuple(RayHits&& hits) {
  return py::make_tuple(std::move(hits.range_m), std::move(hits.hit_map));
}

inline py::tuple to_tuple(const Aabb& box) {
  return py::make_tuple(box.min, box.max);
}

void define_params(py::module_& m);
void define_map(py::module_& m);
void define_world(py::module_& m);
void define_prep(py::module_& m);
void define_sensors(py::module_& m);
void define_localization(py::module_& m);
void define_pipeline(py::module_& m);
void define_dynamics(py::module_& m);
void define_control(py::module_& m);
void define_loop(py::module_& m);
void define_tracker(py::module_& m);
void define_safety(py::module_& m);
void define_planning(py::module_& m);

}  // namespace dronument::bindings
