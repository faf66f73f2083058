# SPDX-License-Identifier: BSD-3-Clause
# planning: what the depth camera has seen (a dense free / occupied voxel grid) and A* paths on
# a traversability grid within the front camera's elevation limit.
dronument_block(planning
  SOURCES src/seen_space.cpp src/grid_planner.cpp
  PUBLIC dronument::core)
