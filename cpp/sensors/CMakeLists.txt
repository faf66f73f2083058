# SPDX-License-Identifier: BSD-3-Clause
# sensors: trajectories with multirotor attitude, recorded state histories, and the simulated lidar,
# rangefinders, IMUs and depth camera that ray-cast into a World, whole spans or step by step.
dronument_block(sensors
  SOURCES src/trajectory.cpp src/state_history.cpp src/scene.cpp src/streams.cpp src/sensors.cpp
          src/sensor_suite.cpp
  PUBLIC dronument::core dronument::world)
