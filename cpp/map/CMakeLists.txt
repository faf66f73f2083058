# SPDX-License-Identifier: BSD-3-Clause
# map: occupancy octree (OctoMap), dense voxel grid, distance field, fast ray casting.
dronument_block(map
  SOURCES src/octree_file.cpp src/occupancy_map.cpp src/voxel_grid.cpp src/distance_field.cpp
          src/ray_caster.cpp src/survey_integration.cpp
  PUBLIC dronument::core octomap octomath)
target_include_directories(dronument_map SYSTEM PUBLIC ${OCTOMAP_INCLUDE_DIRS})
