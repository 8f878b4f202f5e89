add_library(marths_common
  config.cpp
  dds.cpp
  ground_motion.cpp
  metrics.cpp
  node.cpp
  qos.cpp
  rt_loop.cpp
)
add_library(marths::common ALIAS marths_common)
target_include_directories(marths_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_common PUBLIC marths_idl CycloneDDS::ddsc yaml-cpp fmt::fmt CLI11::CLI11 Threads::Threads)
marths_warnings(marths_common)
