# libFuzzer targets (MARTHS_FUZZ=ON, clang, ASan + UBSan: preset `fuzz`).
# One target per input that crosses a boundary; scripts/fuzz.sh runs each
# from its seed corpus (corpus/<name>/) with its dictionary (dict/<name>.dict,
# if there is one). Adding a target is one line:
#   marths_fuzz(<name> <libraries...> [SOURCES <more sources...>])   # fuzz_<name>.cpp
set(MARTHS_FUZZ_BIN ${PROJECT_BINARY_DIR}/fuzz)
set(MARTHS_FUZZ_LIST ${MARTHS_FUZZ_BIN}/targets.txt)
file(WRITE ${MARTHS_FUZZ_LIST} "")
add_custom_target(marths_fuzz_targets)

function(marths_fuzz name)
  cmake_parse_arguments(F "" "" "SOURCES" ${ARGN})
  add_executable(fuzz_${name} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp ${F_SOURCES})
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(fuzz_${name} PRIVATE MARTHS_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
    MARTHS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(fuzz_${name} PRIVATE ${F_UNPARSED_ARGUMENTS})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${MARTHS_FUZZ_BIN})
  marths_warnings(fuzz_${name})
  add_dependencies(marths_fuzz_targets fuzz_${name})
  file(APPEND ${MARTHS_FUZZ_LIST} "${name}\n")
endfunction()

# Files.
marths_fuzz(test_definition marths_core)
marths_fuzz(set_override marths_core)
marths_fuzz(ground_motion marths_core)
marths_fuzz(pin_file marths_lbcb)
marths_fuzz(calibration marths_core)
marths_fuzz(matrix_market marths_numsub_model)
marths_fuzz(model_json marths_core)
marths_fuzz(controller_file marths_controller_model)
marths_fuzz(hosts marths_dds SOURCES ${PROJECT_SOURCE_DIR}/services/marths/hosts.cpp)
marths_fuzz(instrument_log marths_instrument_log)

# What a service does with a received DDS sample (any bytes in its fields).
marths_fuzz(controller_samples marths_controller_model marths_lbcb)
marths_fuzz(plant_samples marths_plant_model)
marths_fuzz(numsub_samples marths_numsub_model)

# Datagrams and messages from other programs: a real-time target's scans and
# the plant's commands (UDP), OpenFresco clients' setup and messages (TCP).
marths_fuzz(udp_datagram marths_udp_layout)
marths_fuzz(openfresco_messages marths_openfresco_protocol)
