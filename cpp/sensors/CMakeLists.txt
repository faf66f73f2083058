# SPDX-License-Identifier: BSD-3-Clause
# sensors: trajectories with multirotor attitude, and the simulated lidar, rangefinders, IMUs and
# depth camera that ray-cast into a World.
dronument_block(sensors
  SOURCES src/trajectory.cpp src/scene.cpp src/sensors.cpp
  PUBLIC dronument::core dronument::world)
