# LBCB geometry and kinematics: math only (Eigen), shared by controller and plant.
add_library(marths_lbcb lbcb_geometry.cpp lbcb_kinematics.cpp)
add_library(marths::lbcb ALIAS marths_lbcb)
target_include_directories(marths_lbcb PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_lbcb PUBLIC Eigen3::Eigen)
marths_warnings(marths_lbcb)

# The math library: units, the test definition, ground motions, metrics, the
# loop's timing statistics and the file formats. It links no DDS, so pure
# tests and offline procedures do not either.
add_library(marths_core
  config.cpp
  config_structure.cpp
  formats/calibration.cpp
  formats/controller_file.cpp
  formats/json.cpp
  formats/model.cpp
  formats/run_summary.cpp
  formats/resolved_test.cpp
  ground_motion.cpp
  metrics.cpp
  mode.cpp
  rt_loop.cpp
)
add_library(marths::core ALIAS marths_core)
target_include_directories(marths_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_core PUBLIC marths_lbcb marths_udp yaml-cpp fmt::fmt nlohmann_json::nlohmann_json Threads::Threads)
marths_warnings(marths_core)

# Excitation signals (multisine, chirp, noise) with FFTW: the excite service
# plays them, `marths sysid` estimates against them.
add_library(marths_excitation excitation.cpp calibration_pattern.cpp)
target_include_directories(marths_excitation PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_excitation PUBLIC marths_core PkgConfig::FFTW3)
marths_warnings(marths_excitation)

# The DDS library: RAII handles, QoS, the service node and its lifecycle,
# DDS Security.
add_library(marths_dds dds/dds.cpp dds/node.cpp dds/qos.cpp dds/security.cpp)
add_library(marths::dds ALIAS marths_dds)
target_include_directories(marths_dds PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_dds PUBLIC marths_core marths_idl CycloneDDS::ddsc CLI11::CLI11)
marths_warnings(marths_dds)

# The datagram layouts of a real-time target (common/udp/layout.hpp): pure
# code, no sockets, no DDS; and the UDP socket the plant's udp backend and
# marths-rig use.
add_library(marths_udp_layout udp/layout.cpp)
target_include_directories(marths_udp_layout PUBLIC ${PROJECT_SOURCE_DIR})
marths_warnings(marths_udp_layout)
add_library(marths_udp udp/socket.cpp)
target_link_libraries(marths_udp PUBLIC marths_udp_layout)
marths_warnings(marths_udp)
