# SPDX-License-Identifier: BSD-3-Clause
# prep: map preparation from a laser survey (filters, ground plane, ground injection, LZF).
find_package(PCL 1.10 REQUIRED COMPONENTS common sample_consensus)
dronument_block(prep
  SOURCES src/cloud_filters.cpp src/ground.cpp src/lzf.cpp
  PUBLIC dronument::core
  PRIVATE ${PCL_LIBRARIES})
target_include_directories(dronument_prep SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
