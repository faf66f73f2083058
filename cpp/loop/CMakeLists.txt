# SPDX-License-Identifier: BSD-3-Clause
# loop: the closed loop flown lockstep at the dynamics rate: dynamics, sensors from the flown
# states, the localization pipeline, the reference stage and the controllers.
dronument_block(loop
  SOURCES src/reference_tracker.cpp src/mpc_reference.cpp src/closed_loop.cpp src/supervision.cpp
          src/fault_drill.cpp
  PUBLIC dronument::dynamics dronument::sensors dronument::pipeline dronument::control
          dronument::tracker dronument::safety)
