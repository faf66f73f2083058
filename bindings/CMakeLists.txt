# SPDX-License-Identifier: BSD-3-Clause
# The private compiled module dronument._core: one binding file per block.
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.12 CONFIG REQUIRED)
pybind11_add_module(_core MODULE module.cpp params.cpp map.cpp world.cpp prep.cpp sensors.cpp localization.cpp pipeline.cpp
                            dynamics.cpp control.cpp loop.cpp tracker.cpp safety.cpp planning.cpp)
target_link_libraries(_core PRIVATE dronument::map dronument::world dronument::prep dronument::sensors dronument::mcl dronument::refinement dronument::pipeline
                                    dronument::baselines dronument::dynamics dronument::control dronument::loop dronument::tracker dronument::safety dronument::planning)
dronument_warnings(_core)
install(TARGETS _core LIBRARY DESTINATION dronument)
