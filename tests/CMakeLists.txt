find_package(doctest REQUIRED)
find_package(orocos_kdl REQUIRED)

# One doctest main for every unit-test executable.
add_library(kincal_doctest_main STATIC doctest_main.cpp)
target_link_libraries(kincal_doctest_main PUBLIC doctest::doctest)

# kincal_add_test(NAME SOURCES... [LIBRARIES ...]): a doctest executable registered with ctest.
function(kincal_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBRARIES" ${ARGN})
  add_executable(${name} ${ARG_SOURCES} ${ARG_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE kincal::core kincal_doctest_main kincal_warnings ${ARG_LIBRARIES})
  add_dependencies(${name} kincal_hdf5)  # result files: the module core/src/hdf5_module.cpp opens
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR}/plugins/models/builtin ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    KINCAL_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    KINCAL_BINARY_DIR="${CMAKE_BINARY_DIR}"
    KINCAL_TEST_DATA_DIR="${CMAKE_SOURCE_DIR}/tests/data"
    KINCAL_TEST_PLUGIN_DIR="${CMAKE_BINARY_DIR}/test_plugins"
    KINCAL_CLI="$<TARGET_FILE:kincal_cli>")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=")
endfunction()

kincal_add_test(test_chain SOURCES test_chain.cpp)
kincal_add_test(test_kdl SOURCES test_kdl.cpp)
target_include_directories(test_kdl SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS})
target_link_libraries(test_kdl PRIVATE ${orocos_kdl_LIBRARIES})
kincal_add_test(test_model SOURCES test_model.cpp)
kincal_add_test(test_linalg SOURCES test_linalg.cpp)
kincal_add_test(test_anthropometry SOURCES test_anthropometry.cpp)
kincal_add_test(test_registry SOURCES test_registry.cpp)
add_subdirectory(plugins)
add_dependencies(test_registry kincal_test_plugins)

# The command line, driven from outside as a user would (Debian's python3, not the one on PATH).
find_program(KINCAL_SYSTEM_PYTHON /usr/bin/python3 REQUIRED)
add_test(NAME test_cli COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cli.py
         $<TARGET_FILE:kincal_cli>)
set_tests_properties(test_cli PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=")

# Later issues add their tests in pieces of their own.
file(GLOB KINCAL_TEST_PIECES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(piece ${KINCAL_TEST_PIECES})
  include(${piece})
endforeach()

kincal_add_test(test_lvm SOURCES test_lvm.cpp)
kincal_add_test(test_lvm_parts SOURCES test_lvm_parts.cpp)  # the reader's pieces (core/src/lvm/)
target_include_directories(test_lvm_parts PRIVATE ${CMAKE_SOURCE_DIR}/core/src)

# cmake --install, then an out-of-tree plugin built with find_package(kincal) and loaded.
add_test(NAME test_install COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install/test_install.sh ${CMAKE_SOURCE_DIR}
         ${CMAKE_BINARY_DIR})
set_tests_properties(test_install PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=" RUN_SERIAL ON)

# The bad-input suite: one row per case in tests/cli/bad_input/cases_*.py.
add_test(NAME test_bad_input COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_bad_input.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})

# Output files under concurrency, signals, a file size limit and a held HDF5 lock.
add_test(NAME test_output_safety COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_output_safety.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
kincal_add_test(test_isolated SOURCES test_isolated.cpp)  # work in a child with limits (kincal/isolated.hpp)
kincal_add_test(test_output_file SOURCES test_output_file.cpp LIBRARIES ${HDF5_C_LIBRARIES})
target_include_directories(test_output_file SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})

# A sanitizer build stops a child at the sanitizer's report where libhdf5 misbehaves: the rows of the
# bad-input suite that differ there read this (tests/cli/bad_input/cases_hdf5_child.py, cases_fuzz.py).
if(KINCAL_SANITIZE)
  set_property(TEST test_bad_input APPEND PROPERTY ENVIRONMENT KINCAL_SANITIZED=1)
endif()
