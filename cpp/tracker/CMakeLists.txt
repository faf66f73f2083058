# SPDX-License-Identifier: BSD-3-Clause
# tracker: the MPC reference generator (a virtual vehicle per axis driven by a condensed QP
# solved with a dual active-set method) that feeds the position controller.
dronument_block(tracker
  SOURCES src/tracker_params.cpp src/horizon_model.cpp src/dual_active_set.cpp src/mpc_tracker.cpp
  PUBLIC dronument::core)
