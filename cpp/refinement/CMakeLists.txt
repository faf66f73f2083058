# SPDX-License-Identifier: BSD-3-Clause
# refinement: the local refinement's pieces: the ICP target Q = Q_pla \ Q_occ, the 2-D ICP, the
# scan bundle and the vertical estimate from the rangefinders.
dronument_block(refinement
  SOURCES src/scan_target.cpp src/icp2d.cpp src/bundle.cpp src/vertical.cpp
  PUBLIC dronument::map)
