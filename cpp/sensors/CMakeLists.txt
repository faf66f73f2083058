# SPDX-License-Identifier: BSD-3-Clause
# sensors: trajectories with multirotor attitude, and the simulated lidar, rangefinders, IMUs and
# depth camera that ray-cast into a World.
add_library(dronument_sensors
  src/trajectory.cpp
  src/scene.cpp
  src/sensors.cpp)
add_library(dronument::sensors ALIAS dronument_sensors)
target_include_directories(dronument_sensors PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dronument_sensors PUBLIC dronument::core dronument::world)
dronument_warnings(dronument_sensors)
