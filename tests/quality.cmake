# The quality status, the exports (CSV, JSON, MATLAB through matio, the dh_table model), the
# provenance and the Python reader, end to end; and the report in Debian's headless Chromium.
add_test(NAME test_quality COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_quality.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_quality PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=")
add_test(NAME test_report COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_report.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_report PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=" TIMEOUT 900)
# The provenance of every kind of result file (run, batch and shard summary, compare, study), and
# the study's temporary folders removed on a signal.
add_test(NAME test_provenance COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_provenance.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_provenance PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=" TIMEOUT 900)
