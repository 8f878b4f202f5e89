set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

# Two kinds of program live here:
#  - the processes of the loop, one folder each: numsub, controller, plant,
#    recorder, excite. Each has a pure model (a library, no DDS) and a node.
#  - marths/: the operator's command and its offline procedures
#    (calibrate, sysid, design), which reach the loop only over DDS.
# No process of the loop links another's code or the offline procedures'.

# ---- numsub ----------------------------------------------------------------
add_library(marths_numsub_model numsub/numsub_model.cpp numsub/structure_models.cpp
  numsub/nonlinear_elements.cpp numsub/structure_config.cpp numsub/input_checks.cpp
  numsub/first_order_system.cpp numsub/cached_solver.cpp numsub/schur_solver.cpp
  numsub/cholmod_ldlt.cpp numsub/newmark.cpp numsub/sundials_integrator.cpp
  numsub/cvode_reference.cpp)
target_include_directories(marths_numsub_model PUBLIC ${PROJECT_SOURCE_DIR})
# KLU comes with SuiteSparse (libsuitesparse-dev), a dependency of libsundials-dev.
find_library(KLU_LIBRARY klu REQUIRED)
find_path(KLU_INCLUDE_DIR klu.h PATH_SUFFIXES suitesparse REQUIRED)
# CHOLMOD (same package): newmark's LDL^T; its triangular solve measured
# about 1.7x faster than Eigen's simplicial one.
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
target_include_directories(marths_numsub_model SYSTEM PUBLIC ${KLU_INCLUDE_DIR})
target_link_libraries(marths_numsub_model PUBLIC marths_core Eigen3::Eigen SUNDIALS::arkode_shared
  SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared SUNDIALS::sunlinsolklu_shared SUNDIALS::sunmatrixsparse_shared
  SUNDIALS::sunlinsoldense_shared SUNDIALS::sunmatrixdense_shared ${KLU_LIBRARY} ${CHOLMOD_LIBRARY})
target_link_libraries(marths_numsub_model PRIVATE fmt::fmt)
marths_warnings(marths_numsub_model)

add_executable(marths-numsub numsub/numsub_node.cpp)
target_link_libraries(marths-numsub PRIVATE marths_dds marths_numsub_model)
marths_warnings(marths-numsub)

# ---- plant -----------------------------------------------------------------
add_library(marths_plant_model plant/plant_model.cpp plant/lbcb_plant.cpp plant/uncertainty.cpp)
target_include_directories(marths_plant_model PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_plant_model PUBLIC Eigen3::Eigen marths_lbcb PRIVATE fmt::fmt)
marths_warnings(marths_plant_model)

# The emulated box's parameters from a test definition, and the emulator
# behind the hardware interface (the plant's emulator backend and marths-rig).
add_library(marths_plant_config plant/lbcb_config.cpp plant/emulator_hardware.cpp)
target_link_libraries(marths_plant_config PUBLIC marths_core marths_plant_model)
marths_warnings(marths_plant_config)

# The udp backend: a real-time target behind the hardware interface.
add_library(marths_plant_udp plant/udp_hardware.cpp)
target_include_directories(marths_plant_udp PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_plant_udp PUBLIC marths_core marths_udp)
marths_warnings(marths_plant_udp)

add_executable(marths-plant plant/plant_node.cpp)
target_link_libraries(marths-plant PRIVATE marths_dds marths_plant_model marths_plant_config marths_plant_udp)
marths_warnings(marths-plant)

# ---- rig: the emulator as a real-time target behind UDP ----------------------
# Not a process of the loop: it stands where a lab's Speedgoat or dSPACE
# target stands, so it runs the plant's emulator, and speaks only UDP.
add_executable(marths-rig rig/rig_node.cpp)
target_link_libraries(marths-rig PRIVATE marths_plant_config marths_udp marths_instrument_log CLI11::CLI11)
marths_warnings(marths-rig)

# ---- controller ------------------------------------------------------------
# Compensator design (paper 3.3 iv): the feedforward inverse of marths
# sysid's model and the LQG/LTR feedback; `marths design` writes them.
add_library(marths_design marths/design/feedforward.cpp marths/design/riccati.cpp marths/design/lqg.cpp)
target_include_directories(marths_design PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_design PUBLIC Eigen3::Eigen marths_core PRIVATE yaml-cpp fmt::fmt)
marths_warnings(marths_design)

# The controller's blocks (compensator, feedback, baseline, and the tick's
# chain that runs them): math only. They read marths design's results through
# common/formats (marths_core), not the design. The offline design (marths
# design) links them too, to check a design.
add_library(marths_controller_model controller/compensator.cpp controller/feedback.cpp
  controller/baseline_compensator.cpp controller/controller_loop.cpp controller/parameters.cpp
  controller/benchmark_sample.cpp controller/adaptive_stroke.cpp controller/controller_setup.cpp)
target_include_directories(marths_controller_model PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_controller_model PUBLIC Eigen3::Eigen marths_core PRIVATE fmt::fmt)
marths_warnings(marths_controller_model)

# Quasi-static calibration of the LBCB (Ceres), offline; the controller loads its
# file through common/formats.
add_library(marths_calibrate marths/calibrate/calibration.cpp marths/calibrate/time_match.cpp)
target_include_directories(marths_calibrate PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_calibrate PUBLIC marths_core marths_excitation marths_lbcb yaml-cpp PRIVATE Ceres::ceres fmt::fmt)
marths_warnings(marths_calibrate)

add_executable(marths-controller controller/controller_node.cpp)
target_link_libraries(marths-controller PRIVATE marths_dds marths_controller_model)
marths_warnings(marths-controller)

# ---- recorder --------------------------------------------------------------
# Every sample of a test into a MATLAB v7.3 (HDF5) file.
add_library(marths_recorder_file recorder/recorder_file.cpp recorder/record_reader.cpp)
target_include_directories(marths_recorder_file PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_recorder_file PUBLIC PkgConfig::HDF5_SERIAL PRIVATE fmt::fmt)
marths_warnings(marths_recorder_file)

add_executable(marths-recorder recorder/recorder_node.cpp)
target_link_libraries(marths-recorder PRIVATE marths_dds marths_recorder_file)
marths_warnings(marths-recorder)

# ---- instrument: a rig's reference instrument log on ReferencePose ---------
add_library(marths_instrument_log instrument/instrument_log.cpp)
target_include_directories(marths_instrument_log PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_instrument_log PUBLIC marths_core PRIVATE fmt::fmt)
marths_warnings(marths_instrument_log)
add_executable(marths-instrument instrument/instrument_node.cpp)
target_link_libraries(marths-instrument PRIVATE marths_dds marths_instrument_log)
marths_warnings(marths-instrument)

# ---- excite: the excitation in numsub's place, for marths sysid -------------
add_executable(marths-excite excite/excite_node.cpp)
target_link_libraries(marths-excite PRIVATE marths_dds marths_excitation)
marths_warnings(marths-excite)

# ---- openfresco: an OpenFresco experimental site in numsub's place ----------
# The two protocols' messages as pure functions on bytes (the entry points of
# a fuzz target: decode_simapp_sizes, decode_actor_*, decode_message) and the
# client's DOFs and units against the interface's; no sockets, no DDS.
add_library(marths_openfresco_protocol openfresco/protocol.cpp openfresco/site_mapping.cpp)
target_include_directories(marths_openfresco_protocol PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_openfresco_protocol PUBLIC marths_core PRIVATE fmt::fmt)
marths_warnings(marths_openfresco_protocol)

add_executable(marths-openfresco openfresco/openfresco_node.cpp)
target_link_libraries(marths-openfresco PRIVATE marths_dds marths_openfresco_protocol)
marths_warnings(marths-openfresco)

# ---- marths: the operator's command and its offline procedures -------------
# System identification (paper 3.3 iii): H1 with Welch averaging (FFTW3),
# the MIMO fit (Ceres) and the emulator's linearised response.
add_library(marths_sysid marths/sysid/frf.cpp marths/sysid/fit.cpp marths/sysid/emulator_frf.cpp)
target_include_directories(marths_sysid PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_sysid PUBLIC marths_core marths_excitation marths_lbcb Eigen3::Eigen
  PRIVATE PkgConfig::FFTW3 Ceres::ceres marths_plant_config marths_calibrate fmt::fmt)
marths_warnings(marths_sysid)

# The dashboard's page and uPlot (npm uplot 1.6.31, dist/uPlot.iife.min.js and
# uPlot.min.css, with its MIT licence), built into `marths`.
set(www ${CMAKE_CURRENT_SOURCE_DIR}/marths/dashboard/www)
set(www_assets kIndexHtml=${www}/index.html kUplotJs=${www}/uPlot.iife.min.js kUplotCss=${www}/uPlot.min.css
  kUplotLicense=${www}/uPlot.LICENSE)
add_custom_command(OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cpp
  COMMAND ${CMAKE_COMMAND} "-DASSETS=${www_assets}" -DOUT=${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cpp
    -P ${PROJECT_SOURCE_DIR}/cmake/embed_assets.cmake
  DEPENDS ${www}/index.html ${www}/uPlot.iife.min.js ${www}/uPlot.min.css ${www}/uPlot.LICENSE
    ${PROJECT_SOURCE_DIR}/cmake/embed_assets.cmake
  VERBATIM)

add_executable(marths marths/main.cpp marths/run.cpp marths/process.cpp marths/summary.cpp marths/ctl.cpp marths/param_client.cpp
  marths/dashboard.cpp ${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cpp
  marths/monitor.cpp marths/report.cpp marths/kinematics_cmd.cpp marths/calibrate_cmd.cpp
  marths/hosts.cpp marths/deploy_cmd.cpp marths/sysid_cmd.cpp marths/design_cmd.cpp marths/benchmark_eval.cpp marths/simulate.cpp)
# numsub's model: the RTHS benchmark's reference response, offline (benchmark_eval.hpp).
target_link_libraries(marths PRIVATE marths_dds marths_calibrate marths_recorder_file marths_instrument_log marths_plant_config marths_sysid
  marths_design marths_controller_model marths_numsub_model PkgConfig::HTTPLIB nlohmann_json::nlohmann_json)
target_compile_definitions(marths PRIVATE MARTHS_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
  # `marths report` and `marths sysid` also look beside the binary; these are the source tree's copies.
  MARTHS_REPORT_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/report.py"
  MARTHS_SYSID_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/sysid_plots.py")
marths_warnings(marths)

install(TARGETS marths marths-numsub marths-controller marths-plant marths-rig marths-recorder marths-excite marths-instrument marths-openfresco RUNTIME DESTINATION bin)
install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/report.py ${PROJECT_SOURCE_DIR}/scripts/sysid_plots.py
  DESTINATION share/marths)
