# SPDX-License-Identifier: BSD-3-Clause
# map: occupancy octree (OctoMap), dense voxel grid, distance field, fast ray casting.
add_library(dronument_map
  src/octree_file.cpp
  src/occupancy_map.cpp
  src/voxel_grid.cpp
  src/distance_field.cpp
  src/ray_caster.cpp
  src/survey_integration.cpp)
add_library(dronument::map ALIAS dronument_map)
target_include_directories(dronument_map PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(dronument_map SYSTEM PUBLIC ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(dronument_map PUBLIC dronument::core octomap octomath)
dronument_warnings(dronument_map)
