# LBCB geometry and kinematics: math only (Eigen), shared by controller and plant.
add_library(marths_lbcb lbcb_geometry.cpp lbcb_kinematics.cpp)
add_library(marths::lbcb ALIAS marths_lbcb)
target_include_directories(marths_lbcb PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_lbcb PUBLIC Eigen3::Eigen)
marths_warnings(marths_lbcb)

add_library(marths_common
  config.cpp
  config_structure.cpp
  dds.cpp
  ground_motion.cpp
  metrics.cpp
  node.cpp
  qos.cpp
  rt_loop.cpp
  security.cpp
)
add_library(marths::common ALIAS marths_common)
target_include_directories(marths_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_common PUBLIC marths_lbcb marths_idl CycloneDDS::ddsc yaml-cpp fmt::fmt CLI11::CLI11 Threads::Threads)
marths_warnings(marths_common)
