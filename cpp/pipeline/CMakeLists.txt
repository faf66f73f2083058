# SPDX-License-Identifier: BSD-3-Clause
# pipeline: the whole localization (MCL, local refinement, Kalman filter) under the supervisor
# that starts, gates and resets each stage.
dronument_block(pipeline
  SOURCES src/supervisor.cpp src/localizer.cpp
  PUBLIC dronument::mcl dronument::refinement dronument::estimation)
