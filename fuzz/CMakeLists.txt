# libFuzzer harnesses (option KINCAL_FUZZ, preset `fuzz`: clang-14 with
# -fsanitize=fuzzer-no-link,address,undefined for everything, -fsanitize=fuzzer for the harnesses).
# `make fuzz` builds the target kincal_fuzz and runs every harness in turn (fuzz/run.sh).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "KINCAL_FUZZ needs clang and libFuzzer (Debian: clang-14, libclang-rt-14-dev); "
                      "configure with the preset fuzz")
endif()

set(KINCAL_FUZZ_DIR ${CMAKE_BINARY_DIR}/fuzz)

# The seed corpora, collected from the shipped data at build time (collect_seeds.cmake).
file(GLOB_RECURSE KINCAL_FUZZ_SEED_SOURCES CONFIGURE_DEPENDS
  ${PROJECT_SOURCE_DIR}/tests/data/lvm/*.lvm ${PROJECT_SOURCE_DIR}/data/samples/*
  ${PROJECT_SOURCE_DIR}/configs/*.json ${PROJECT_SOURCE_DIR}/tests/golden/*.h5
  ${CMAKE_CURRENT_SOURCE_DIR}/seeds/* ${CMAKE_CURRENT_SOURCE_DIR}/regressions/*/*)
add_custom_command(OUTPUT ${KINCAL_FUZZ_DIR}/seeds.stamp
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT_DIR=${KINCAL_FUZZ_DIR}/seeds
          -P ${CMAKE_CURRENT_SOURCE_DIR}/collect_seeds.cmake
  COMMAND ${CMAKE_COMMAND} -E touch ${KINCAL_FUZZ_DIR}/seeds.stamp
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/collect_seeds.cmake ${KINCAL_FUZZ_SEED_SOURCES}
  COMMENT "Collecting the fuzz seed corpora")
add_custom_target(kincal_fuzz_seeds DEPENDS ${KINCAL_FUZZ_DIR}/seeds.stamp)
add_custom_target(kincal_fuzz ALL DEPENDS kincal_fuzz_seeds)
add_dependencies(kincal_fuzz kincal_hdf5)  # the result file reader, opened at run time

# kincal_add_fuzzer(NAME SOURCES...): the harness fuzz_NAME in build-fuzz/fuzz/.
function(kincal_add_fuzzer name)
  add_executable(fuzz_${name} ${ARGN})
  target_link_libraries(fuzz_${name} PRIVATE kincal::core)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(fuzz_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${KINCAL_FUZZ_DIR})
  add_dependencies(kincal_fuzz fuzz_${name})
endfunction()

kincal_add_fuzzer(lvm fuzz_lvm.cpp)
kincal_add_fuzzer(session fuzz_session.cpp)
kincal_add_fuzzer(config fuzz_config.cpp)
kincal_add_fuzzer(hdf5 fuzz_hdf5.cpp)
# The touch reader is internal to `kincal identify`: the harness compiles identify.cpp in, and
# links what that file's command needs from the other command-line sources.
kincal_add_fuzzer(touches fuzz_touches.cpp ${PROJECT_SOURCE_DIR}/core/src/cli/commands.cpp
  ${PROJECT_SOURCE_DIR}/core/src/cli/help.cpp)
target_link_libraries(fuzz_touches PRIVATE Boost::program_options)
