# Long touch holds with noisy analog gyros read as still (the tolerance allows for the gyros' own
# noise over the window); a window inside a move still does not.
add_test(NAME test_stillness COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_stillness.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_stillness PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=")
