set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

# Pure models: math only, no DDS, each tested alone.
add_library(marths_numsub_model numsub/numsub_model.cpp numsub/structure_models.cpp
  numsub/nonlinear_elements.cpp numsub/integrators.cpp numsub/structure_config.cpp)
target_include_directories(marths_numsub_model PUBLIC ${PROJECT_SOURCE_DIR})
# KLU comes with SuiteSparse (libsuitesparse-dev), a dependency of libsundials-dev.
find_library(KLU_LIBRARY klu REQUIRED)
find_path(KLU_INCLUDE_DIR klu.h PATH_SUFFIXES suitesparse REQUIRED)
# CHOLMOD (same package): newmark's LDL^T; its triangular solve measured
# about 1.7x faster than Eigen's simplicial one.
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
target_include_directories(marths_numsub_model SYSTEM PUBLIC ${KLU_INCLUDE_DIR})
target_link_libraries(marths_numsub_model PUBLIC Eigen3::Eigen SUNDIALS::arkode_shared SUNDIALS::cvode_shared
  SUNDIALS::nvecserial_shared SUNDIALS::sunlinsolklu_shared SUNDIALS::sunmatrixsparse_shared
  SUNDIALS::sunlinsoldense_shared SUNDIALS::sunmatrixdense_shared ${KLU_LIBRARY} ${CHOLMOD_LIBRARY})
target_link_libraries(marths_numsub_model PRIVATE fmt::fmt)
marths_warnings(marths_numsub_model)

add_library(marths_plant_model plant/plant_model.cpp plant/lbcb_plant.cpp plant/uncertainty.cpp)
target_include_directories(marths_plant_model PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_plant_model PUBLIC Eigen3::Eigen marths_lbcb PRIVATE fmt::fmt)
marths_warnings(marths_plant_model)

# Quasi-static calibration of the LBCB (Ceres), offline; the controller loads its file.
find_package(Ceres REQUIRED)
add_library(marths_calibrate calibrate/calibration.cpp)
target_include_directories(marths_calibrate PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_calibrate PUBLIC marths_plant_model marths_lbcb yaml-cpp PRIVATE Ceres::ceres)
marths_warnings(marths_calibrate)

# The emulated box's parameters from a test definition.
add_library(marths_plant_config plant/lbcb_config.cpp)
target_link_libraries(marths_plant_config PUBLIC marths_common marths_plant_model)
marths_warnings(marths_plant_config)

# Services: one executable each.
add_executable(marths-numsub numsub/numsub_node.cpp)
target_link_libraries(marths-numsub PRIVATE marths_common marths_numsub_model)
marths_warnings(marths-numsub)

add_executable(marths-controller controller/controller_node.cpp)
target_link_libraries(marths-controller PRIVATE marths_common marths_calibrate)
marths_warnings(marths-controller)

add_executable(marths-plant plant/plant_node.cpp)
target_link_libraries(marths-plant PRIVATE marths_common marths_plant_model marths_plant_config)
marths_warnings(marths-plant)

add_executable(marths launcher/main.cpp launcher/run.cpp launcher/process.cpp launcher/summary.cpp launcher/ctl.cpp
  launcher/monitor.cpp launcher/report.cpp launcher/kinematics_cmd.cpp launcher/calibrate_cmd.cpp
  launcher/hosts.cpp launcher/deploy_cmd.cpp)
target_link_libraries(marths PRIVATE marths_common marths_calibrate marths_plant_config)
target_compile_definitions(marths PRIVATE MARTHS_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
# `marths report` also looks beside the binary; this is the source tree's copy.
target_compile_definitions(marths PRIVATE MARTHS_REPORT_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/report.py")
marths_warnings(marths)

install(TARGETS marths marths-numsub marths-controller marths-plant RUNTIME DESTINATION bin)

# The recorder: every sample of a test into a MATLAB v7.3 (HDF5) file.
# Debian's libhdf5-dev, found through pkg-config (its CMake package is the MPI one).
find_package(PkgConfig REQUIRED)
pkg_check_modules(HDF5_SERIAL REQUIRED IMPORTED_TARGET hdf5-serial)
add_library(marths_recorder_file recorder/recorder_file.cpp)
target_include_directories(marths_recorder_file PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_recorder_file PUBLIC PkgConfig::HDF5_SERIAL PRIVATE fmt::fmt)
marths_warnings(marths_recorder_file)

add_executable(marths-recorder recorder/recorder_node.cpp)
target_link_libraries(marths-recorder PRIVATE marths_common marths_recorder_file)
marths_warnings(marths-recorder)
install(TARGETS marths-recorder RUNTIME DESTINATION bin)
install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/report.py DESTINATION share/marths)

# System identification (paper 3.3 iii): the excitation, H1 with Welch
# averaging (FFTW3, Debian's libfftw3-dev through pkg-config), the MIMO fit
# (Ceres) and the emulator's linearised response; marths-excite publishes the
# excitation as Target, `marths sysid` runs it and estimates.
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)
add_library(marths_sysid sysid/excitation.cpp sysid/frf.cpp sysid/fit.cpp sysid/emulator_frf.cpp)
target_include_directories(marths_sysid PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_sysid PUBLIC marths_common marths_lbcb Eigen3::Eigen
  PRIVATE PkgConfig::FFTW3 Ceres::ceres marths_plant_config marths_calibrate fmt::fmt)
marths_warnings(marths_sysid)
add_executable(marths-excite sysid/excite_node.cpp)
target_link_libraries(marths-excite PRIVATE marths_common marths_sysid)
marths_warnings(marths-excite)
target_sources(marths PRIVATE launcher/sysid_cmd.cpp)
target_link_libraries(marths PRIVATE marths_sysid)
target_compile_definitions(marths PRIVATE MARTHS_SYSID_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/sysid_plots.py")
install(TARGETS marths-excite RUNTIME DESTINATION bin)
install(PROGRAMS ${PROJECT_SOURCE_DIR}/scripts/sysid_plots.py DESTINATION share/marths)

# Compensator design (paper 3.3 iv): the feedforward inverse of marths
# sysid's model; `marths design` writes it, the controller runs it.
add_library(marths_design design/json_io.cpp design/feedforward.cpp design/riccati.cpp design/lqg.cpp
  controller/compensator.cpp controller/feedback.cpp controller/baseline_compensator.cpp)
target_include_directories(marths_design PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_design PUBLIC Eigen3::Eigen PRIVATE yaml-cpp fmt::fmt)
marths_warnings(marths_design)
target_link_libraries(marths-controller PRIVATE marths_design)
target_sources(marths PRIVATE launcher/design_cmd.cpp)
target_link_libraries(marths PRIVATE marths_design)
