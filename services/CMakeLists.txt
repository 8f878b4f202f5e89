set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

# Pure models: math only, no DDS, each tested alone.
add_library(marths_numsub_model numsub/numsub_model.cpp)
target_include_directories(marths_numsub_model PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_numsub_model PUBLIC Eigen3::Eigen SUNDIALS::arkode_shared SUNDIALS::nvecserial_shared)
marths_warnings(marths_numsub_model)

add_library(marths_plant_model plant/plant_model.cpp plant/lbcb_plant.cpp)
target_include_directories(marths_plant_model PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(marths_plant_model PUBLIC Eigen3::Eigen marths_lbcb)
marths_warnings(marths_plant_model)

# Services: one executable each.
add_executable(marths-numsub numsub/numsub_node.cpp)
target_link_libraries(marths-numsub PRIVATE marths_common marths_numsub_model)
marths_warnings(marths-numsub)

add_executable(marths-controller controller/controller_node.cpp)
target_link_libraries(marths-controller PRIVATE marths_common)
marths_warnings(marths-controller)

add_executable(marths-plant plant/plant_node.cpp)
target_link_libraries(marths-plant PRIVATE marths_common marths_plant_model)
marths_warnings(marths-plant)

add_executable(marths launcher/main.cpp launcher/run.cpp launcher/summary.cpp launcher/ctl.cpp)
target_link_libraries(marths PRIVATE marths_common)
marths_warnings(marths)

install(TARGETS marths marths-numsub marths-controller marths-plant RUNTIME DESTINATION bin)
