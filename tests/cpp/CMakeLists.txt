# SPDX-License-Identifier: BSD-3-Clause
# One GoogleTest executable per test file.
include(GoogleTest)

function(dronument_test name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest_main)
  dronument_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "DRONUMENT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

dronument_test(test_octree_file dronument::map)
dronument_test(test_occupancy_map dronument::map)
dronument_test(test_distance_field dronument::map)
dronument_test(test_ray_caster dronument::map dronument::world)
dronument_test(test_world dronument::world)
dronument_test(test_prep dronument::prep)
dronument_test(test_sensors dronument::sensors)
dronument_test(test_localization dronument::mcl dronument::refinement)
dronument_test(test_local_refinement dronument::refinement dronument::estimation)
dronument_test(test_supervisor dronument::pipeline)
dronument_test(test_dynamics dronument::dynamics)
dronument_test(test_control dronument::control dronument::dynamics)
dronument_test(test_sensor_suite dronument::sensors dronument::dynamics)
dronument_test(test_loop dronument::loop)
dronument_test(test_tracker dronument::tracker)
dronument_test(test_safety dronument::safety)
dronument_test(test_planning dronument::planning)
