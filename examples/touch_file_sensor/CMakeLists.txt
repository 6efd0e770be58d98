# An out-of-tree sensor plugin, built against an installed kincal:
#   cmake -S examples/touch_file_sensor -B build-tf -DCMAKE_PREFIX_PATH=<kincal prefix>
#   cmake --build build-tf
#   KINCAL_PLUGIN_PATH=build-tf kincal plugins
cmake_minimum_required(VERSION 3.25)
project(touch_file_sensor LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(kincal 0.1 REQUIRED)
kincal_add_plugin(sensor touch_file SOURCES touch_file_sensor.cpp)
