# SPDX-License-Identifier: BSD-3-Clause
# dynamics: the multirotor's rigid body, rotors and aerodynamics (RK4), the stack-effect wind
# field with gusts, and contact of the guarded airframe with a World.
dronument_block(dynamics
  SOURCES src/multirotor_params.cpp src/multirotor.cpp src/wind_field.cpp src/contact.cpp src/run.cpp
  PUBLIC dronument::core dronument::world)
