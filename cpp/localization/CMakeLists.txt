# SPDX-License-Identifier: BSD-3-Clause
# localization: Monte Carlo localization in the 3-D map (likelihood field and beam models,
# KLD sampling, Augmented MCL) and its message-driven front end.
dronument_block(localization
  SOURCES src/likelihood_field.cpp src/mcl.cpp src/global_localizer.cpp src/scan_target.cpp src/icp2d.cpp
          src/local_refinement.cpp src/localizer.cpp
  PUBLIC dronument::map dronument::estimation)
