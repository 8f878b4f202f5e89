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

if(MARTHS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
