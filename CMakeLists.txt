# SPDX-License-Identifier: BSD-3-Clause
# Dronument: map-based localization of micro aerial vehicles in historical monuments.
cmake_minimum_required(VERSION 3.18...3.31)
# C is declared because Debian's PCL/VTK configs reference MPI::MPI_C.
project(dronument VERSION 0.1.0 LANGUAGES C CXX)
# Quiet Debian's PCL config under newer CMake (it resets policies in its own scope).
set(CMAKE_POLICY_DEFAULT_CMP0144 NEW)
set(CMAKE_POLICY_DEFAULT_CMP0167 NEW)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DRONUMENT_BUILD_TESTS "Build the GoogleTest suite" ON)
option(DRONUMENT_BUILD_PYTHON "Build the Python extension dronument._core" OFF)
option(DRONUMENT_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(SKBUILD)
  set(DRONUMENT_BUILD_PYTHON ON)
  set(DRONUMENT_BUILD_TESTS OFF)
endif()

if(DRONUMENT_SANITIZE)
  # Every undefined behaviour is an error; frames kept for readable reports.
  # Eigen stops trusting malloc's alignment under AddressSanitizer and frees its own way, while
  # the uninstrumented PCL allocates with malloc: the same assumption on both sides of the library.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
                      -DEIGEN_MALLOC_ALREADY_ALIGNED=1)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(octomap REQUIRED)

function(dronument_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wno-deprecated-copy -fno-math-errno)
endfunction()

# One library per block: dronument_block(NAME SOURCES ... [PUBLIC deps] [PRIVATE deps]).
function(dronument_block name)
  cmake_parse_arguments(BLOCK "" "" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  add_library(dronument_${name} ${BLOCK_SOURCES})
  add_library(dronument::${name} ALIAS dronument_${name})
  target_include_directories(dronument_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(dronument_${name} PUBLIC ${BLOCK_PUBLIC} PRIVATE ${BLOCK_PRIVATE})
  dronument_warnings(dronument_${name})
endfunction()

add_subdirectory(cpp)

if(DRONUMENT_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()

if(DRONUMENT_BUILD_TESTS)
  find_package(GTest QUIET)
  if(GTest_FOUND)
    enable_testing()
    add_subdirectory(tests/cpp)
  else()
    message(WARNING "GoogleTest not found (Debian: libgtest-dev): the C++ tests are not built")
  endif()
endif()
