# Held-out validation (the validate stage) and the exit code of a run whose status is failed, end to
# end on simulated sessions.
add_test(NAME test_validate COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_validate.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_validate PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=" TIMEOUT 900)
