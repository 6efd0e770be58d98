find_package(benchmark REQUIRED)
find_package(orocos_kdl REQUIRED)

add_executable(bench_kinematics bench_kinematics.cpp)
target_link_libraries(bench_kinematics PRIVATE kincal::core benchmark::benchmark ${orocos_kdl_LIBRARIES})
target_include_directories(bench_kinematics PRIVATE ${CMAKE_SOURCE_DIR}/plugins/models)
target_include_directories(bench_kinematics SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS})
