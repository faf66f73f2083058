# SPDX-License-Identifier: BSD-3-Clause
# safety: the fault-detection state machine (ranked reactions, flight modes, the operator) and the
# battery discharge model it watches. Pure: time comes in, nothing reads a clock.
dronument_block(safety
  SOURCES src/battery.cpp src/safety_params.cpp src/safety_checks.cpp src/safety_supervisor.cpp
          src/transitions.cpp src/names.cpp
  PUBLIC dronument::core)
