cmake_minimum_required(VERSION 3.25)
project(marths VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "" FORCE)
endif()

option(MARTHS_BUILD_TESTS "Build the tests" ON)
option(MARTHS_WERROR "Treat warnings as errors" OFF)
# AddressSanitizer + UndefinedBehaviorSanitizer on every target (a separate
# build directory: scripts/sanitize.sh, preset `asan`).
option(MARTHS_SANITIZE "Build with ASan and UBSan" OFF)
# The libFuzzer targets of tests/fuzz (clang; implies MARTHS_SANITIZE; preset
# `fuzz`, scripts/fuzz.sh).
option(MARTHS_FUZZ "Build the libFuzzer targets (clang)" OFF)
if(MARTHS_FUZZ OR MARTHS_SANITIZE)
  # Any undefined behaviour stops the program (a finding, not a log line);
  # libstdc++'s assertions check every operator[] and front()/back().
  set(MARTHS_SANITIZER_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer)
  add_compile_options(${MARTHS_SANITIZER_FLAGS} -D_GLIBCXX_ASSERTIONS)
  add_link_options(${MARTHS_SANITIZER_FLAGS})
endif()
if(MARTHS_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "MARTHS_FUZZ needs clang (libFuzzer): cmake --preset fuzz, or -DCMAKE_CXX_COMPILER=clang++ "
      "-DCMAKE_C_COMPILER=clang")
  endif()
  # Coverage feedback from the project's own code, not only the targets.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Every dependency is a Debian package (scripts/setup.sh installs them).
find_package(CycloneDDS REQUIRED)
find_package(SUNDIALS 6.4 REQUIRED COMPONENTS arkode cvode nvecserial)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 QUIET)
if(NOT CLI11_FOUND)
  # Debian's libcli11-dev ships the header without a CMake package.
  find_path(CLI11_INCLUDE_DIR CLI/CLI.hpp REQUIRED)
  add_library(CLI11::CLI11 INTERFACE IMPORTED)
  target_include_directories(CLI11::CLI11 INTERFACE ${CLI11_INCLUDE_DIR})
endif()
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Ceres REQUIRED)
# Through pkg-config: FFTW3 (the excitation and sysid's spectra) and HDF5
# (the recorder's MAT v7.3 files; Debian's CMake package is the MPI one).
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET GLOBAL fftw3)
pkg_check_modules(HDF5_SERIAL REQUIRED IMPORTED_TARGET GLOBAL hdf5-serial)
# marths dashboard: the embeddable HTTP server (server-sent events).
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)

# One strict warning set, applied per target.
function(marths_warnings target)
  # C++ only: idlc's generated C sources are compiled into the same targets.
  target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wpedantic
    -Wshadow -Wconversion -Wno-sign-conversion -Wnon-virtual-dtor -Wold-style-cast>)
  if(MARTHS_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# The topic types, compiled by idlc into a C library.
idlc_generate(TARGET marths_idl FILES idl/marths.idl WARNINGS no-implicit-extensibility)

add_subdirectory(common)
add_subdirectory(services)

# The libraries a target links, directly or through others (for the layout
# check: the controller must link no plant, calibration or design code).
function(marths_link_closure target out_var)
  set(seen "")
  set(queue ${target})
  while(queue)
    list(POP_FRONT queue t)
    string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" t "${t}")
    if(NOT TARGET "${t}")
      continue()
    endif()
    get_target_property(real "${t}" ALIASED_TARGET)
    if(real)
      set(t ${real})
    endif()
    if(t IN_LIST seen)
      continue()
    endif()
    list(APPEND seen ${t})
    get_target_property(type ${t} TYPE)
    set(deps "")
    if(NOT type STREQUAL "INTERFACE_LIBRARY")
      get_target_property(direct ${t} LINK_LIBRARIES)
      if(direct)
        list(APPEND deps ${direct})
      endif()
    endif()
    get_target_property(iface ${t} INTERFACE_LINK_LIBRARIES)
    if(iface)
      list(APPEND deps ${iface})
    endif()
    list(APPEND queue ${deps})
  endwhile()
  set(${out_var} "${seen}" PARENT_SCOPE)
endfunction()
marths_link_closure(marths-controller controller_links)
file(WRITE ${PROJECT_BINARY_DIR}/controller_links.txt "${controller_links}")

if(MARTHS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MARTHS_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
