# SPDX-License-Identifier: BSD-3-Clause
# control: the SO(3) acceleration-tracking controller (Lee et al. 2010), the autopilot's body-rate
# loop and the mixer from collective thrust and body torques to rotor speeds.
dronument_block(control
  SOURCES src/so3_controller.cpp src/rate_controller.cpp src/mixer.cpp src/flight_control.cpp
  PUBLIC dronument::core dronument::dynamics)
