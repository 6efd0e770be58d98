# The everyday workflows through the command line: compare (solvers side by side, a stage a solver
# cannot do, repeats), check (named elements, @config by JSON pointer, patterns, tolerance files,
# metadata, the gyro_adc + ceres_lm goldens).
add_test(NAME test_workflows COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_workflows.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_workflows PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=")

# The JSON Schemas of docs/schema/: kincal schema prints them; every shipped config, session and
# touch file validates (python3-jsonschema); bad files fail the schema and kincal's parser alike.
add_test(NAME test_schema COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_schema.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_schema PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=")
