# SPDX-License-Identifier: BSD-3-Clause
# mcl: Monte Carlo localization in the 3-D map (likelihood field and beam models, KLD sampling,
# Augmented MCL) and its message-driven front end (inertial navigation, de-skewed scans,
# rangefinders).
dronument_block(mcl
  SOURCES src/likelihood_field.cpp src/mcl.cpp src/scan_matcher.cpp src/global_localizer.cpp
  PUBLIC dronument::map dronument::estimation)
