# A session's subject_info: written by simulate, stored in the result, the prior's stature from it
# (a batch of two statures gets two priors).
add_test(NAME test_subject COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_subject.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_subject PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=")

# The same in C++: subject_info parsed and written back, carried into the recording; DH rows naming
# body parameters; a model's simulation defaults (dh_table's too).
kincal_add_test(test_subject_info SOURCES test_subject_info.cpp)
add_dependencies(test_subject_info kincal_sensor_virtual_subject kincal_sensor_gyro_adc kincal_model_dh6 kincal_model_dh12)
