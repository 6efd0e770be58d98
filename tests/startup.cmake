# What a process loads: fk and identify without HDF5, matio, libcrypto, Ceres, NLopt; the HDF5
# module and matio at first use; a missing HDF5 module is an error naming it.
add_test(NAME test_startup COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_startup.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_startup PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=")
