find_package(GTest REQUIRED)
include(GoogleTest)

# One test executable per unit, named after it.
function(marths_test name label)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE MARTHS_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
    MARTHS_SOURCE_DIR="${PROJECT_SOURCE_DIR}" MARTHS_BIN_DIR="${PROJECT_BINARY_DIR}/bin")
  marths_warnings(${name})
  gtest_discover_tests(${name} PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 30)
endfunction()

marths_test(test_ground_motion unit unit/test_ground_motion.cpp)
target_link_libraries(test_ground_motion PRIVATE marths_common)

marths_test(test_numsub_model unit unit/test_numsub_model.cpp)
target_link_libraries(test_numsub_model PRIVATE marths_numsub_model)

marths_test(test_plant_model unit unit/test_plant_model.cpp)
target_link_libraries(test_plant_model PRIVATE marths_plant_model)

marths_test(test_config unit unit/test_config.cpp)
target_link_libraries(test_config PRIVATE marths_common)

marths_test(test_metrics unit unit/test_metrics.cpp)
target_link_libraries(test_metrics PRIVATE marths_common)

marths_test(test_controller_model unit unit/test_controller_model.cpp)
target_include_directories(test_controller_model PRIVATE ${PROJECT_SOURCE_DIR})

marths_test(test_rt_loop unit unit/test_rt_loop.cpp)
target_link_libraries(test_rt_loop PRIVATE marths_common)

# Real Cyclone DDS participants on loopback, one domain per test.
marths_test(test_dds_qos dds integration/test_dds_qos.cpp)
target_link_libraries(test_dds_qos PRIVATE marths_common)

marths_test(test_end_to_end dds integration/test_end_to_end.cpp)
add_dependencies(test_end_to_end marths marths-numsub marths-controller marths-plant)

# The recorder's file and the monitor's arithmetic, without DDS.
marths_test(test_recorder unit integration/test_recorder.cpp)
target_link_libraries(test_recorder PRIVATE marths_recorder_file)

marths_test(test_monitor unit integration/test_monitor.cpp ${PROJECT_SOURCE_DIR}/services/launcher/monitor.cpp)
target_link_libraries(test_monitor PRIVATE marths_common)

# The recorder, monitor and report end to end, read back by h5py (an
# independent reader), one DDS domain per test (61..67).
set(MARTHS_PY_TESTS
  "test_recorder.py:Recorder.test_complete_record"
  "test_recorder.py:Recorder.test_plant_killed_mid_test"
  "test_recorder.py:Recorder.test_recorder_killed_keeps_flushed_rows"
  "test_recorder.py:Recorder.test_report_makes_plots"
  "test_recorder.py:Recorder.test_report_fails_clearly_without_record"
  "test_monitor.py:Monitor.test_paused_service_counts_deadline_misses"
  "test_monitor.py:Monitor.test_steady_lockstep_counts_none")
foreach(entry ${MARTHS_PY_TESTS})
  string(REPLACE ":" ";" parts ${entry})
  list(GET parts 0 script)
  list(GET parts 1 name)
  add_test(NAME py.${name} COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/integration/${script} ${name})
  set_tests_properties(py.${name} PROPERTIES LABELS dds TIMEOUT 180
    ENVIRONMENT "MARTHS_BIN_DIR=${PROJECT_BINARY_DIR}/bin;MARTHS_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endforeach()
add_custom_target(marths_py_test_deps ALL DEPENDS marths marths-numsub marths-controller marths-plant marths-recorder)

# The six-actuator LBCB: kinematics and the emulated box, math only.
marths_test(test_lbcb_kinematics unit unit/test_lbcb_kinematics.cpp)
target_link_libraries(test_lbcb_kinematics PRIVATE marths_lbcb)
marths_test(test_lbcb_plant unit unit/test_lbcb_plant.cpp)
target_link_libraries(test_lbcb_plant PRIVATE marths_plant_model)

# Benchmarks (not tests): build with the project, run by hand.
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(bench_kinematics bench/bench_kinematics.cpp)
  target_compile_definitions(bench_kinematics PRIVATE MARTHS_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  target_link_libraries(bench_kinematics PRIVATE marths_lbcb benchmark::benchmark_main)
endif()

# The numerical substructure at scale: models, elements, integrators.
marths_test(test_numsub_structure unit unit/test_numsub_structure.cpp)
target_link_libraries(test_numsub_structure PRIVATE marths_numsub_model marths_common)
marths_test(test_numsub_integrators unit unit/test_numsub_integrators.cpp)
target_link_libraries(test_numsub_integrators PRIVATE marths_numsub_model marths_common)
if(benchmark_FOUND)
  add_executable(bench_numsub bench/bench_numsub.cpp)
  target_link_libraries(bench_numsub PRIVATE marths_numsub_model benchmark::benchmark)
endif()

# Quasi-static calibration of the emulated box against the paper's bounds.
marths_test(test_calibration unit unit/test_calibration.cpp)
target_link_libraries(test_calibration PRIVATE marths_calibrate)

# The general numerical substructure over real DDS (domains 70-74).
marths_test(test_numsub_end_to_end dds integration/test_numsub_end_to_end.cpp)
add_dependencies(test_numsub_end_to_end marths marths-numsub marths-controller marths-plant)
marths_test(test_config_structure unit unit/test_config_structure.cpp)
target_link_libraries(test_config_structure PRIVATE marths_common)
marths_test(test_numsub_alloc unit unit/test_numsub_alloc.cpp)
target_link_libraries(test_numsub_alloc PRIVATE marths_numsub_model)
