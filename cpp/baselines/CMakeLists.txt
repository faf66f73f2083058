# SPDX-License-Identifier: BSD-3-Clause
# baselines: reference implementations from the field's usual libraries, for side-by-side
# accuracy and speed (PCL's IterativeClosestPoint with the same rejectors as ours).
find_package(PCL 1.10 REQUIRED COMPONENTS common kdtree search registration)
dronument_block(baselines
  SOURCES src/pcl_icp.cpp
  PUBLIC dronument::refinement
  PRIVATE ${PCL_LIBRARIES})
target_include_directories(dronument_baselines SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_options(dronument_baselines PRIVATE -Wno-array-bounds)  # from Eigen inside PCL templates
