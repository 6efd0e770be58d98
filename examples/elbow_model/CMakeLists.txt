# An out-of-tree model plugin, built against an installed kincal (README, "Plugins"):
#   cmake -S examples/elbow_model -B build-elbow -DCMAKE_PREFIX_PATH=<kincal prefix>   # find_package(kincal)
#   cmake --build build-elbow                                                        # kincal_add_plugin(...)
#   KINCAL_PLUGIN_PATH=build-elbow kincal plugins                                    # listed, usable by name
cmake_minimum_required(VERSION 3.25)
project(elbow_model LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(kincal 0.1 REQUIRED)
kincal_add_plugin(model elbow SOURCES elbow_model.cpp)
