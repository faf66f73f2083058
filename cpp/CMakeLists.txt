# SPDX-License-Identifier: BSD-3-Clause
# One library per architectural block; each links only what it uses.
add_subdirectory(core)
add_subdirectory(map)
add_subdirectory(world)
add_subdirectory(prep)
add_subdirectory(sensors)
add_subdirectory(dynamics)
add_subdirectory(estimation)
add_subdirectory(mcl)
add_subdirectory(refinement)
add_subdirectory(pipeline)
add_subdirectory(baselines)
add_subdirectory(tracker)
