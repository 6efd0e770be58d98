# An out-of-tree model plugin, built against an installed kincal:
#   cmake -S examples/elbow_model -B build-example -DCMAKE_PREFIX_PATH=<kincal prefix>
#   cmake --build build-example
#   KINCAL_PLUGIN_PATH=build-example kincal plugins
cmake_minimum_required(VERSION 3.25)
project(elbow_model LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(kincal 0.1 REQUIRED)
kincal_add_plugin(model elbow SOURCES elbow_model.cpp)
