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

# A Python test case, run by Debian's /usr/bin/python3 (its python3-numpy,
# -scipy, -h5py): marths_py_test(SCRIPT CASE LABEL TIMEOUT [ENV VAR=VALUE...]).
# The CTest name is py.CASE; the script lives beside this file.
function(marths_py_test script case label timeout)
  add_test(NAME py.${case} COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/${script} ${case})
  set_tests_properties(py.${case} PROPERTIES LABELS ${label} TIMEOUT ${timeout}
    ENVIRONMENT "MARTHS_BIN_DIR=${PROJECT_BINARY_DIR}/bin;MARTHS_SOURCE_DIR=${PROJECT_SOURCE_DIR};${ARGN}")
endfunction()

marths_test(test_ground_motion unit unit/test_ground_motion.cpp)
target_link_libraries(test_ground_motion PRIVATE marths_core)

marths_test(test_numsub_model unit unit/test_numsub_model.cpp)
target_link_libraries(test_numsub_model PRIVATE marths_numsub_model)

marths_test(test_plant_model unit unit/test_plant_model.cpp)
target_link_libraries(test_plant_model PRIVATE marths_plant_model)

marths_test(test_config unit unit/test_config.cpp)
target_link_libraries(test_config PRIVATE marths_core)

marths_test(test_metrics unit unit/test_metrics.cpp)
target_link_libraries(test_metrics PRIVATE marths_core)

marths_test(test_controller_model unit unit/test_controller_model.cpp)
target_include_directories(test_controller_model PRIVATE ${PROJECT_SOURCE_DIR})
# The controller's tick as a block (targets and scans in, commands out), and
# that it allocates nothing; the plant's step likewise. No DDS linked.
marths_test(test_controller_loop unit unit/test_controller_loop.cpp)
target_link_libraries(test_controller_loop PRIVATE marths_controller_model marths_lbcb)
# The actuator-space adaptation against known plants, alone and in the loop.
marths_test(test_adaptive_stroke unit unit/test_adaptive_stroke.cpp)
target_link_libraries(test_adaptive_stroke PRIVATE marths_controller_model)
marths_test(test_controller_parameters unit unit/test_controller_parameters.cpp)
target_link_libraries(test_controller_parameters PRIVATE marths_controller_model)
marths_test(test_controller_alloc unit unit/test_controller_alloc.cpp unit/alloc_counter.cpp)
target_link_libraries(test_controller_alloc PRIVATE marths_controller_model marths_design marths_lbcb)
marths_test(test_plant_alloc unit unit/test_plant_alloc.cpp unit/alloc_counter.cpp)
target_link_libraries(test_plant_alloc PRIVATE marths_plant_model)

# The datagram layouts of a real-time target against hand-written bytes.
marths_test(test_udp_layout unit unit/test_udp_layout.cpp)
target_link_libraries(test_udp_layout PRIVATE marths_udp_layout)

# The plant's hardware interface: the emulator step for step against its
# models, the udp backend against a target played on loopback.
marths_test(test_plant_hardware unit unit/test_plant_hardware.cpp unit/alloc_counter.cpp)
target_link_libraries(test_plant_hardware PRIVATE marths_plant_config marths_plant_udp)

marths_test(test_rt_loop unit unit/test_rt_loop.cpp)
target_link_libraries(test_rt_loop PRIVATE marths_core)

# Real Cyclone DDS participants on loopback, one domain per test.
marths_test(test_dds_qos dds integration/test_dds_qos.cpp)
target_link_libraries(test_dds_qos PRIVATE marths_dds)

marths_test(test_end_to_end dds integration/test_end_to_end.cpp)
target_link_libraries(test_end_to_end PRIVATE nlohmann_json::nlohmann_json marths_recorder_file)
add_dependencies(test_end_to_end marths marths-numsub marths-controller marths-plant marths-excite marths-recorder
  marths-instrument marths-rig)

# The recorder's file and the monitor's arithmetic, without DDS.
marths_test(test_recorder unit integration/test_recorder.cpp)
target_link_libraries(test_recorder PRIVATE marths_recorder_file)

marths_test(test_monitor unit integration/test_monitor.cpp ${PROJECT_SOURCE_DIR}/services/marths/monitor.cpp)
target_link_libraries(test_monitor PRIVATE marths_dds)
# The dashboard's plot history: fixed storage, nothing allocated per sample;
# its plots as JSON, read back by nlohmann.
marths_test(test_dashboard_history unit unit/test_dashboard_history.cpp unit/alloc_counter.cpp)
target_include_directories(test_dashboard_history PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(test_dashboard_history PRIVATE fmt::fmt nlohmann_json::nlohmann_json)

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
  marths_py_test(integration/${script} ${name} dds 180)
endforeach()
add_custom_target(marths_py_test_deps ALL DEPENDS marths marths-numsub marths-controller marths-plant marths-recorder)

# The six-actuator LBCB: kinematics and the emulated box, math only.
marths_test(test_lbcb_kinematics unit unit/test_lbcb_kinematics.cpp)
target_link_libraries(test_lbcb_kinematics PRIVATE marths_lbcb)
marths_test(test_lbcb_plant unit unit/test_lbcb_plant.cpp)
target_link_libraries(test_lbcb_plant PRIVATE marths_plant_model)

# Benchmarks (not tests): build with the project, run by hand.
# The UDP hop to a real-time target (scripts/bench_udp.sh).
add_executable(bench_udp bench/bench_udp.cpp)
target_link_libraries(bench_udp PRIVATE marths_core marths_udp CLI11::CLI11)
set_target_properties(bench_udp PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
marths_warnings(bench_udp)

find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(bench_kinematics bench/bench_kinematics.cpp)
  target_compile_definitions(bench_kinematics PRIVATE MARTHS_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  target_link_libraries(bench_kinematics PRIVATE marths_lbcb benchmark::benchmark_main)
  # The +adaptive modes' per-tick cost (BENCHMARKS.md).
  add_executable(bench_adaptive_stroke bench/bench_adaptive_stroke.cpp)
  target_compile_definitions(bench_adaptive_stroke PRIVATE MARTHS_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  target_link_libraries(bench_adaptive_stroke PRIVATE marths_controller_model marths_lbcb benchmark::benchmark_main)
endif()

# The numerical substructure at scale: models, elements, integrators.
marths_test(test_numsub_structure unit unit/test_numsub_structure.cpp)
target_link_libraries(test_numsub_structure PRIVATE marths_numsub_model)
marths_test(test_numsub_integrators unit unit/test_numsub_integrators.cpp)
target_link_libraries(test_numsub_integrators PRIVATE marths_numsub_model)
if(benchmark_FOUND)
  add_executable(bench_numsub bench/bench_numsub.cpp)
  target_link_libraries(bench_numsub PRIVATE marths_numsub_model benchmark::benchmark)
endif()

# Quasi-static calibration of the emulated box against the paper's bounds.
marths_test(test_calibration unit unit/test_calibration.cpp)
target_link_libraries(test_calibration PRIVATE marths_calibrate marths_plant_model)

# Hosts files (marths run --hosts, marths deploy), parsing and DDS profiles.
marths_test(test_hosts_file unit unit/test_hosts_file.cpp ${PROJECT_SOURCE_DIR}/services/marths/hosts.cpp)
target_include_directories(test_hosts_file PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(test_hosts_file PRIVATE marths_dds)

# The cross-site deadline against qos.link_latency (real DDS, domain 84).
marths_test(test_cross_site_deadline dds system/test_cross_site_deadline.cpp)
target_link_libraries(test_cross_site_deadline PRIVATE marths_dds)

# Multi-host system tests: three hosts as network namespaces, one
# test with a plain link and one with a delayed, lossy site link. They need
# root, `ip netns` and iptables; without them they are skipped (exit 77) with
# the reason. Domain ids 80-83; namespaces prefixed mh<a|b|c|d>-.
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(NETFILTER_QUEUE QUIET IMPORTED_TARGET libnetfilter_queue)
endif()
if(NETFILTER_QUEUE_FOUND)
  add_executable(netdelay system/netdelay.cpp)
  target_link_libraries(netdelay PRIVATE PkgConfig::NETFILTER_QUEUE)
  set_target_properties(netdelay PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
  set(MARTHS_NETDELAY ${PROJECT_BINARY_DIR}/bin/netdelay)
else()
  message(STATUS "libnetfilter_queue not found: the delayed-link system test will be skipped")
  set(MARTHS_NETDELAY "")
endif()
foreach(name test_three_hosts_like_loopback test_delayed_lossy_site_link test_delayed_link_slows_down
    test_other_record_on_one_host_does_not_start
    test_deploy_up_start_status_down)
  add_test(NAME system.${name} COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/system/test_hosts.py ${name})
  set_tests_properties(system.${name} PROPERTIES LABELS system TIMEOUT 240 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE
    ENVIRONMENT "MARTHS_BIN_DIR=${PROJECT_BINARY_DIR}/bin;MARTHS_SOURCE_DIR=${PROJECT_SOURCE_DIR};MARTHS_NETDELAY=${MARTHS_NETDELAY}")
endforeach()
# DDS Security end to end (domains 93..99): certified services, and an
# intruder program without certificates or without permission.
add_executable(marths-intruder integration/intruder.cpp)
target_link_libraries(marths-intruder PRIVATE marths_dds)
marths_warnings(marths-intruder)
marths_test(test_security dds integration/test_security.cpp)
target_compile_definitions(test_security PRIVATE MARTHS_INTRUDER="$<TARGET_FILE:marths-intruder>")
add_dependencies(test_security marths marths-numsub marths-controller marths-plant marths-recorder marths-intruder)
# System identification: excitation, H1, MIMO fit, the emulator's
# linearised response (math only), and marths sysid end to end (domain 75).
marths_test(test_sysid unit unit/test_sysid.cpp)
target_link_libraries(test_sysid PRIVATE marths_sysid marths_plant_config)
marths_py_test(integration/test_sysid.py Sysid.test_end_to_end dds 240)
add_custom_target(marths_sysid_test_deps ALL DEPENDS marths marths-excite marths-controller marths-plant marths-recorder)
# The test's state machine (TestControl -> TestState) and the hold's time rate.
marths_test(test_test_state_machine unit unit/test_test_state_machine.cpp)
target_include_directories(test_test_state_machine PRIVATE ${PROJECT_SOURCE_DIR})
# The controller's slow-down of the test's time for late Targets.
marths_test(test_late_target_pacer unit unit/test_late_target_pacer.cpp)
target_include_directories(test_late_target_pacer PRIVATE ${PROJECT_SOURCE_DIR})

# Faults, bad input and the test's state machine end to end, one
# DDS domain per test (85..92), records read back by h5py.
add_executable(inject_sample integration/inject_sample.cpp)
target_link_libraries(inject_sample PRIVATE marths_dds)
marths_warnings(inject_sample)
set(MARTHS_FAULT_TESTS
  "Faults.test_hold_then_resume_keeps_the_result"
  "Faults.test_abort_ramps_down_bounded"
  "Faults.test_numsub_killed"
  "Faults.test_controller_killed"
  "Faults.test_plant_killed"
  "Faults.test_numsub_killed_while_held"
  "Faults.test_bad_samples_are_refused")
foreach(name ${MARTHS_FAULT_TESTS})
  marths_py_test(integration/test_faults.py ${name} dds 180 "MARTHS_INJECT=$<TARGET_FILE:inject_sample>")
endforeach()
add_dependencies(marths_py_test_deps inject_sample)
# Late Targets in realtime: numsub paused, the controller slows down (domains 140-141).
marths_py_test(integration/test_late_targets.py LateTargets.test_numsub_paused_slows_down_and_completes dds 180)
# The general numerical substructure over real DDS (domains 70-74).
marths_test(test_numsub_end_to_end dds integration/test_numsub_end_to_end.cpp)
add_dependencies(test_numsub_end_to_end marths marths-numsub marths-controller marths-plant)
marths_test(test_config_structure unit unit/test_config_structure.cpp)
target_link_libraries(test_config_structure PRIVATE marths_core)
marths_test(test_numsub_alloc unit unit/test_numsub_alloc.cpp unit/alloc_counter.cpp)
target_link_libraries(test_numsub_alloc PRIVATE marths_numsub_model)
marths_test(test_numsub_step unit unit/test_numsub_step.cpp)
target_link_libraries(test_numsub_step PRIVATE marths_numsub_model)
# Compensator design (feedforward inverse of the identified model) and the
# controller's Compensator block, math only.
marths_test(test_design unit unit/test_design.cpp)
target_link_libraries(test_design PRIVATE marths_design marths_controller_model)
# Feedforward compensation of the paper example end to end (domain 100).
foreach(name test_feedforward_paper_example test_bad_settings_are_named)
  marths_py_test(integration/test_compensation.py Compensation.${name} dds 200)
endforeach()
marths_test(test_riccati unit unit/test_riccati.cpp)
target_link_libraries(test_riccati PRIVATE marths_design)
# LQG/LTR feedback design against scipy, and the controller's Feedback block.
marths_test(test_lqg unit unit/test_lqg.cpp)
target_link_libraries(test_lqg PRIVATE marths_design marths_sysid marths_controller_model)
# plant.uncertainty.seed: the benchmark's uncertainty, drawn per seed.
marths_test(test_plant_uncertainty unit unit/test_plant_uncertainty.cpp)
target_link_libraries(test_plant_uncertainty PRIVATE marths_plant_config)
# ff+fb (LQG/LTR) compensation of the paper example end to end, nominal and
# five perturbed plants (domains 110-113), each the whole record.
foreach(name test_ff_fb_paper_example test_perturbed_plants test_bad_settings_are_named)
  marths_py_test(integration/test_ffb.py FeedforwardFeedback.${name} dds 300)
endforeach()
# Five whole-record runs, two at a time: 3.5 min here with the machine shared.
set_tests_properties(py.FeedforwardFeedback.test_perturbed_plants PROPERTIES TIMEOUT 900)
# The classical baseline compensator (extrapolation over the identified delay), math only.
marths_test(test_baseline_compensator unit unit/test_baseline_compensator.cpp)
target_link_libraries(test_baseline_compensator PRIVATE marths_design marths_controller_model)
# The multi-axial case (3D frame, x-y ground motion, six DOF on the box) with
# feedforward end to end (domain 120).
marths_py_test(integration/test_multiaxial.py Multiaxial.test_feedforward_every_dof_under_1_5_pct dds 200)
# The controller's tunable parameters changed while a lockstep ff+fb run of
# the paper example goes on (marths ctl get|set; domain 191), beside its
# twin without the change (domain 220).
marths_py_test(integration/test_parameters.py Parameters.test_change_while_running dds 400)
# The operator station in headless Chromium during a lockstep ff+fb run
# (marths run --dashboard; domain 193); the screenshot is kept in
# test-artifacts/dashboard.png of the build.
marths_py_test(integration/test_dashboard.py Dashboard.test_operate_from_the_page dds 400
  "MARTHS_ARTIFACT_DIR=${PROJECT_BINARY_DIR}/test-artifacts")
# With DDS Security: the launcher's identity commands, the monitor's page only watches (domain 195).
marths_py_test(integration/test_dashboard.py Dashboard.test_security_identities dds 300)
# Bound to another address (127.0.0.2): nothing without the token printed at the start (domain 201).
marths_py_test(integration/test_dashboard.py Dashboard.test_token_on_another_address dds 300)
# The multi-axial case with ff+fb (the case's weights, a roll-off in the
# design): stable in lockstep, per-DOF RMS bounds (domain 170).
marths_py_test(integration/test_multiaxial_ffb.py MultiaxialFeedback.test_ff_fb_stable_every_dof dds 200)
# The multi-axial case on perturbed plants with the actuator-space adaptation
# beneath ff+fb: every DOF under 1.5 % on two seeds, the nominal no worse
# than ff+fb, converged within 5 s and no growth in the 1 s windows, the
# adaptation's Events in the record, an interlock and a hold freezing it
# (domains 171-174, 230).
foreach(name seed_1_every_dof_under_1_5_pct seed_2_every_dof_under_1_5_pct nominal_no_worse_than_ff_fb
        an_interlock_freezes_it_and_the_record_shows_it a_hold_freezes_it_and_the_record_shows_it)
  marths_py_test(integration/test_multiaxial_adaptive.py MultiaxialAdaptive.test_${name} dds 300)
endforeach()

# The OpenFresco protocols' decoder against hand-written bytes, the client's
# units and DOFs, the numerical section; no sockets, no DDS.
marths_test(test_openfresco_protocol unit unit/test_openfresco_protocol.cpp)
target_link_libraries(test_openfresco_protocol PRIVATE marths_openfresco_protocol)

# OpenFresco clients drive marths: the suite's own client over real TCP
# (both protocols, SI and N-mm, against numsub's run), and every fault
# (domains 175..199).
foreach(name simapp_si_matches_numsub simapp_explicit_newmark_matches_numsub_rms simapp_n_mm_matches_numsub actor_si_matches_numsub actor_n_mm_matches_numsub
    unknown_action_refused wrong_size_refused non_finite_trial_refused trial_past_pose_limit_refused
    actor_unexpected_action_refused absurd_setup_and_other_version_refused silent_client_is_lost_and_ramped_to_rest
    closed_connection_ends_the_test second_client_refused foreign_address_refused no_client_times_out_cleanly)
  marths_py_test(integration/test_openfresco.py OpenFresco.test_${name} dds 300)
endforeach()

# What each loop service does with a received sample (the plant's command,
# numsub's Restoring, the controller's TestControl), as the nodes call it.
# A reference instrument's log (marths-instrument): units, refusals.
marths_test(test_instrument_log unit unit/test_instrument_log.cpp)
target_link_libraries(test_instrument_log PRIVATE marths_instrument_log)

marths_test(test_sample_checks unit unit/test_sample_checks.cpp)
target_include_directories(test_sample_checks PRIVATE ${PROJECT_SOURCE_DIR})

# The inputs the fuzz targets (tests/fuzz) found, each refused with its error.
marths_test(test_fuzz_findings unit unit/test_fuzz_findings.cpp ${PROJECT_SOURCE_DIR}/services/marths/hosts.cpp)
target_include_directories(test_fuzz_findings PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(test_fuzz_findings PRIVATE marths_numsub_model marths_controller_model marths_dds)

# The layout's rules: what the loop's processes include and link, and that a
# pure unit test links no DDS.
set(MARTHS_PURE_TESTS test_ground_motion test_config test_metrics test_rt_loop test_numsub_model test_plant_model
  test_lbcb_kinematics test_controller_model test_openfresco_protocol test_udp_layout test_sample_checks
  test_instrument_log)
set(pure_files "")
foreach(t ${MARTHS_PURE_TESTS})
  list(APPEND pure_files $<TARGET_FILE:${t}>)
endforeach()
add_test(NAME layout.check COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/layout/check_layout.py
  ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR} ${pure_files})
set_tests_properties(layout.check PROPERTIES LABELS unit TIMEOUT 60)

# The file formats (common/formats): written and read back to the bit,
# malformed files named.
marths_test(test_formats unit unit/test_formats.cpp)
target_link_libraries(test_formats PRIVATE marths_core)
# marths design --check: its exit code (the command's code, without DDS).
marths_test(test_design_check unit unit/test_design_check.cpp ${PROJECT_SOURCE_DIR}/services/marths/design_cmd.cpp)
target_link_libraries(test_design_check PRIVATE marths_design marths_sysid marths_plant_config)

# The physical end over UDP: plant.model udp and marths-rig on loopback
# (domains 180..185): the paper example against the in-process emulator, the
# rig killed mid-test, a foreign sender, the target's own status.
foreach(name test_udp_matches_the_in_process_emulator test_rig_killed_holds_and_ramps
    test_foreign_sender_is_refused_and_moves_nothing test_target_status_stops_the_test)
  marths_py_test(integration/test_rig.py Rig.${name} dds 400)
endforeach()
add_dependencies(marths_py_test_deps marths-rig)
# The same faults with the rig on a host of its own: two network namespaces
# joined by a veth pair (root and `ip netns`; otherwise skipped, exit 77).
# Domains 216..219; namespaces prefixed mhr<k|f|t>-.
foreach(name test_rig_killed_holds_and_ramps test_foreign_sender_is_refused_and_moves_nothing
    test_target_status_stops_the_test)
  add_test(NAME system.${name} COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/system/test_rig_hosts.py ${name})
  set_tests_properties(system.${name} PROPERTIES LABELS system TIMEOUT 240 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE
    ENVIRONMENT "MARTHS_BIN_DIR=${PROJECT_BINARY_DIR}/bin;MARTHS_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endforeach()
# The RTHS benchmark: its criteria J1-J9 (test_metrics above), its sample
# controller's discrete filter against scipy's Tustin discretisation.
add_executable(benchmark_sample_response unit/benchmark_sample_response.cpp)
target_link_libraries(benchmark_sample_response PRIVATE marths_controller_model)
marths_warnings(benchmark_sample_response)
marths_py_test(unit/test_benchmark_sample.py BenchmarkSample.test_matches_scipy_tustin unit 60
  "MARTHS_SAMPLE_TOOL=$<TARGET_FILE:benchmark_sample_response>")
# marths simulate against lockstep (domain 221), and what it refuses.
marths_py_test(integration/test_simulate.py Simulate.test_paper_example_same_record_as_lockstep dds 300)
marths_py_test(integration/test_simulate.py Simulate.test_refuses_what_it_cannot_run unit 60)
# The benchmark's case 1 under El Centro end to end in lockstep with each
# compensation (domains 180-183), four whole-record runs two at a time.
marths_py_test(integration/test_rths_benchmark.py RthsBenchmark.test_case1_elcentro_every_mode dds 1800)
# A perturbed plant under ff+fb and ff+fb+adaptive, two whole-record runs at once (domains
# 180-181: a lock keeps it apart from the test above).
marths_py_test(integration/test_rths_benchmark.py RthsBenchmark.test_case1_perturbed_plant_ff_fb_adaptive dds 900)
set_tests_properties(py.RthsBenchmark.test_case1_elcentro_every_mode py.RthsBenchmark.test_case1_perturbed_plant_ff_fb_adaptive
  PROPERTIES RESOURCE_LOCK rths_benchmark_domains)
