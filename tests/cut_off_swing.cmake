# A swing whose downswing crosses a near-singular posture fails instead of reporting the figures of
# another moment; touches made under posture instructions keep the held angles.
add_test(NAME test_cut_off_swing COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_cut_off_swing.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_cut_off_swing PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=")
