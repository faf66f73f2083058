# SPDX-License-Identifier: BSD-3-Clause
# world: analytic scenes (primitives + a uniform grid of them) that simulated sensors ray-cast into.
add_library(dronument_world
  src/primitive.cpp
  src/primitive_grid.cpp
  src/world.cpp
  src/church.cpp)
add_library(dronument::world ALIAS dronument_world)
target_include_directories(dronument_world PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dronument_world PUBLIC dronument::core dronument::map)
dronument_warnings(dronument_world)
