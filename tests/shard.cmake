# kincal batch --shard / merge / --resume / slurm-script and kincal study --shard / --merge, each in
# one process (the real Slurm run is `make test-slurm`, tests/slurm/). Runs in the source folder.
add_test(NAME test_shard COMMAND ${KINCAL_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/cli/test_shard.py
         $<TARGET_FILE:kincal_cli> ${CMAKE_SOURCE_DIR})
set_tests_properties(test_shard PROPERTIES ENVIRONMENT "KINCAL_PLUGIN_PATH=")
