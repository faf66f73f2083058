# SPDX-License-Identifier: BSD-3-Clause
# prep: map preparation from a laser survey (filters, ground plane, ground injection).
find_package(PCL 1.10 REQUIRED COMPONENTS common sample_consensus)
add_library(dronument_prep
  src/cloud_filters.cpp
  src/ground.cpp
  src/lzf.cpp)
add_library(dronument::prep ALIAS dronument_prep)
target_include_directories(dronument_prep PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(dronument_prep SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_link_libraries(dronument_prep PUBLIC dronument::core PRIVATE ${PCL_LIBRARIES})
dronument_warnings(dronument_prep)
