# SPDX-License-Identifier: BSD-3-Clause
# estimation: inertial navigation from the IMUs (attitude, velocity, dead reckoning between
# position and heading corrections).
dronument_block(estimation
  SOURCES src/inertial_navigator.cpp src/odometry.cpp src/pose_filter.cpp
  PUBLIC dronument::core)
