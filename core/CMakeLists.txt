# Every source in src/ belongs to the core library; src/cli/ is the command line.
file(GLOB KINCAL_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
file(GLOB KINCAL_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cli/*.cpp)
add_library(kincal SHARED ${KINCAL_CORE_SOURCES})
add_library(kincal::core ALIAS kincal)
target_include_directories(kincal PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# Public headers include Eigen, nlohmann/json and Boost (config, DLL alias): PUBLIC.
target_link_libraries(kincal
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json Boost::headers
  PRIVATE kincal_warnings ${CMAKE_DL_LIBS} ${HDF5_C_LIBRARIES})
# HDF5 for the result writer alone (core/src/results.cpp); no public header includes it.
target_include_directories(kincal SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(kincal PRIVATE ${HDF5_C_DEFINITIONS})
target_compile_definitions(kincal PRIVATE
  BOOST_DLL_USE_STD_FS
  KINCAL_BUILD_PLUGIN_DIR="${KINCAL_PLUGIN_OUTPUT_DIR}"
  KINCAL_BUILD_LIB_DIR="${CMAKE_BINARY_DIR}/lib"
  KINCAL_VERSION="${PROJECT_VERSION}")
set_target_properties(kincal PROPERTIES
  OUTPUT_NAME kincal
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

add_executable(kincal_cli ${KINCAL_CLI_SOURCES})
set_target_properties(kincal_cli PROPERTIES OUTPUT_NAME kincal RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}
  INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
target_link_libraries(kincal_cli PRIVATE kincal Boost::program_options kincal_warnings)
target_compile_definitions(kincal_cli PRIVATE KINCAL_VERSION="${PROJECT_VERSION}")

# Install: the public headers, the core library, the CLI and a CMake package, so a lab can build
# its own plugin out of tree with find_package(kincal) and kincal_add_plugin().
set_target_properties(kincal PROPERTIES EXPORT_NAME core)
install(TARGETS kincal EXPORT kincalTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/kincal DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS kincal_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
include(CMakePackageConfigHelpers)
set(KINCAL_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/kincal)
install(EXPORT kincalTargets NAMESPACE kincal:: DESTINATION ${KINCAL_CMAKE_DIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/kincalConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/kincalConfig.cmake INSTALL_DESTINATION ${KINCAL_CMAKE_DIR}
  PATH_VARS KINCAL_INSTALL_PLUGIN_DIR)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/kincalConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/kincalConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/kincalConfigVersion.cmake
  ${PROJECT_SOURCE_DIR}/cmake/KincalPlugin.cmake DESTINATION ${KINCAL_CMAKE_DIR})
