# SPDX-License-Identifier: BSD-3-Clause
# world: analytic scenes (primitives + a uniform grid of them) that simulated sensors ray-cast into.
dronument_block(world
  SOURCES src/primitive.cpp src/primitive_grid.cpp src/world.cpp src/church.cpp src/voxel_world.cpp
  PUBLIC dronument::core dronument::map)
