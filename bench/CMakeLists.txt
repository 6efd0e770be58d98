# The benchmarks against the peers (Google Benchmark: KDL, scipy, ingest, batch); scripts/bench.sh runs them and prints one table.
find_package(benchmark REQUIRED)
find_package(orocos_kdl REQUIRED)

add_executable(bench_kinematics bench_kinematics.cpp)
target_link_libraries(bench_kinematics PRIVATE kincal::core kincal_warnings benchmark::benchmark ${orocos_kdl_LIBRARIES})
target_include_directories(bench_kinematics PRIVATE ${CMAKE_SOURCE_DIR}/plugins/models/builtin ${CMAKE_SOURCE_DIR}/tests)
target_include_directories(bench_kinematics SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS})

add_executable(bench_identify bench_identify.cpp)
target_link_libraries(bench_identify PRIVATE kincal::core kincal_warnings benchmark::benchmark)
target_include_directories(bench_identify PRIVATE ${CMAKE_SOURCE_DIR}/plugins/models/builtin)
add_dependencies(bench_identify kincal_solver_ceres_lm kincal_solver_nlopt_simplex kincal_solver_linear_qr)

add_executable(bench_ingest bench_ingest.cpp reference/sha256_own.cpp)
target_link_libraries(bench_ingest PRIVATE kincal::core kincal_warnings benchmark::benchmark)
target_include_directories(bench_ingest PRIVATE ${CMAKE_SOURCE_DIR}/plugins/models/builtin)
add_dependencies(bench_ingest kincal_sensor_gyro_adc kincal_cli)

add_executable(bench_linalg bench_linalg.cpp)
target_link_libraries(bench_linalg PRIVATE kincal::core kincal_warnings benchmark::benchmark)
target_include_directories(bench_linalg PRIVATE ${CMAKE_SOURCE_DIR}/plugins/models/builtin ${CMAKE_CURRENT_SOURCE_DIR})

# The machine's floor for a C++ process (one line through iostream), beside kincal's start-up.
add_executable(bench_cxx_floor bench_cxx_floor.cpp)
