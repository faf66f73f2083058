// SPDX-License-Identifier: BSD-3-Clause
// dronument._core: the compiled core. Users import the typed wrappers in dronument instead.
#include "common.hpp"

PYBIND11_MODULE(_core, m) {
  m.doc() = "Dronument compiled core (private; use the dronument package)";
  dronument::bindings::define_params(m);
  dronument::bindings::define_map(m);
  dronument::bindings::define_world(m);
  dronument::bindings::define_prep(m);
  dronument::bindings::define_sensors(m);
  dronument::bindings::define_localization(m);
  dronument::bindings::define_pipeline(m);
  dronument::bindings::define_dynamics(m);
  dronument::bindings::define_control(m);
  dronument::bindings::define_loop(m);
  dronument::bindings::define_tracker(m);
  dronument::bindings::define_safety(m);
  dronument::bindings::define_planning(m);
}
