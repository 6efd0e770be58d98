cmake_minimum_required(VERSION 3.25)
project(kincal VERSION 0.1.0 DESCRIPTION "Body kinematics from gyro sensors" LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(KINCAL_BUILD_TESTS "Build the test suite" ON)
option(KINCAL_BUILD_BENCH "Build the benchmarks" OFF)
option(KINCAL_WERROR "Treat warnings as errors" OFF)
option(KINCAL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(KINCAL_FUZZ "Build the libFuzzer harnesses in fuzz/ (clang; the preset fuzz)" OFF)

include(GNUInstallDirs)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

# Dependencies (Debian 12 packages; scripts/install-deps.sh installs them).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(NLopt 2.7 REQUIRED)
find_package(Ceres 2.1 REQUIRED)
find_package(Threads REQUIRED)
find_package(OpenSSL 3 REQUIRED)  # headers of libcrypto (EVP); core/src/sha256.cpp loads the library at first use
# matio (MATLAB .mat files) for `kincal export --format mat`.
find_package(PkgConfig REQUIRED)
pkg_check_modules(MATIO REQUIRED IMPORTED_TARGET matio)

# Warnings for our own targets (never -march=native: Eigen's alignment must match Debian's KDL and Ceres).
add_library(kincal_warnings INTERFACE)
target_compile_options(kincal_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                       $<$<BOOL:${KINCAL_WERROR}>:-Werror>)
if(KINCAL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  add_compile_definitions(KINCAL_PIN_PLUGINS)  # plugins stay mapped: leak reports name them
endif()

# Every plugin lands in one folder of the build, which the registry scans first.
set(KINCAL_PLUGIN_OUTPUT_DIR ${CMAKE_BINARY_DIR}/plugins)
set(KINCAL_INSTALL_PLUGIN_DIR ${CMAKE_INSTALL_LIBDIR}/kincal/plugins)
include(KincalPlugin)

add_subdirectory(core)
add_subdirectory(plugins/models)
add_subdirectory(plugins/solvers)
add_subdirectory(plugins/sensors)

if(KINCAL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(KINCAL_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(KINCAL_FUZZ)
  add_subdirectory(fuzz)
endif()
