# An out-of-tree solver plugin, built against an installed kincal:
#   cmake -S examples/gauss_newton_solver -B build-gn -DCMAKE_PREFIX_PATH=<kincal prefix>
#   cmake --build build-gn
#   KINCAL_PLUGIN_PATH=build-gn kincal plugins
cmake_minimum_required(VERSION 3.25)
project(gauss_newton_solver LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(kincal 0.1 REQUIRED)
kincal_add_plugin(solver gauss_newton SOURCES gauss_newton_solver.cpp)
