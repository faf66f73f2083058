# SPDX-License-Identifier: BSD-3-Clause
# core: shared types and argument checks (header-only, Eigen).
add_library(dronument_core INTERFACE)
add_library(dronument::core ALIAS dronument_core)
target_include_directories(dronument_core INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dronument_core INTERFACE Eigen3::Eigen)
