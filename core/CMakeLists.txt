# Every source in src/ belongs to the core library; src/cli/ is the command line.
file(GLOB KINCAL_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/lvm/*.cpp  # the .lvm/CSV parser, split by concern
  ${CMAKE_CURRENT_SOURCE_DIR}/src/mount/*.cpp)  # the mount model: matrix, QR solve, solver
file(GLOB KINCAL_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/cli/*.cpp)
add_library(kincal SHARED ${KINCAL_CORE_SOURCES})
add_library(kincal::core ALIAS kincal)
target_include_directories(kincal PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# Public headers include Eigen, nlohmann/json and Boost (config, DLL alias): PUBLIC.
target_link_libraries(kincal
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json Boost::headers
  PRIVATE kincal_warnings ${CMAKE_DL_LIBS})
# HDF5 for the result file writer and reader alone, in a module next to libkincal.so that
# core/src/hdf5_module.cpp opens at the first result file: libhdf5 brings ~30 libraries (curl,
# ssh, Kerberos, LDAP) whose loading and relocation every process paid at start, fk included.
# A program that writes or reads result files depends on it (add_dependencies), it links nothing.
add_library(kincal_hdf5 MODULE ${CMAKE_CURRENT_SOURCE_DIR}/src/hdf5/result_file.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/hdf5/strings.cpp)
target_link_libraries(kincal_hdf5 PRIVATE kincal kincal_warnings ${HDF5_C_LIBRARIES})
target_include_directories(kincal_hdf5 SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_include_directories(kincal_hdf5 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_definitions(kincal_hdf5 PRIVATE ${HDF5_C_DEFINITIONS})
# The installed targets are linked with their install RPATH, which holds for the build tree too:
# for a rewrite at install CMake would pad the build RPATH with ':', an empty entry, which the
# loader reads as the current directory (a build-tree kincal looked for its libraries there).
set_target_properties(kincal_hdf5 PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON BUILD_WITH_INSTALL_RPATH ON INSTALL_RPATH "$ORIGIN")
install(TARGETS kincal_hdf5 LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
# OpenSSL's EVP declarations for core/src/sha256.cpp, which loads libcrypto at the first digest.
target_include_directories(kincal SYSTEM PRIVATE ${OPENSSL_INCLUDE_DIR})
target_include_directories(kincal PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)  # "lvm/parser.hpp"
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

# The build's git commit and the library versions, for the result files' provenance (checked at
# every build; the header changes only when they do).
add_custom_target(kincal_git_version
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUTPUT=${CMAKE_BINARY_DIR}/generated/kincal_git.h
          "-DLIBRARIES=Ceres ${Ceres_VERSION}, Eigen ${Eigen3_VERSION}, HDF5 ${HDF5_VERSION}, NLopt ${NLopt_VERSION}, Boost ${Boost_VERSION_STRING}, matio ${MATIO_VERSION}"
          -P ${PROJECT_SOURCE_DIR}/cmake/git_version.cmake
  BYPRODUCTS ${CMAKE_BINARY_DIR}/generated/kincal_git.h VERBATIM)
add_dependencies(kincal kincal_git_version)
target_include_directories(kincal PRIVATE ${CMAKE_BINARY_DIR}/generated)

add_executable(kincal_cli ${KINCAL_CLI_SOURCES})
set_target_properties(kincal_cli PROPERTIES OUTPUT_NAME kincal RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}
  BUILD_WITH_INSTALL_RPATH ON INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR};$ORIGIN/lib")  # installed; the build tree
target_link_libraries(kincal_cli PRIVATE kincal Boost::program_options kincal_warnings)
add_dependencies(kincal_cli kincal_hdf5)  # opened at run time, not linked
# matio's header only: core/src/cli/export.cpp opens the library at the first .mat export (linked, it
# and its libhdf5 would load with every command). Its soname from the library's file name.
target_include_directories(kincal_cli SYSTEM PRIVATE ${MATIO_INCLUDE_DIRS})
target_link_libraries(kincal_cli PRIVATE ${CMAKE_DL_LIBS})
find_library(KINCAL_MATIO_LIBRARY NAMES matio HINTS ${MATIO_LIBRARY_DIRS})
file(REAL_PATH "${KINCAL_MATIO_LIBRARY}" KINCAL_MATIO_REAL)
get_filename_component(KINCAL_MATIO_REAL_NAME "${KINCAL_MATIO_REAL}" NAME)
if(KINCAL_MATIO_REAL_NAME MATCHES "^(libmatio\\.so\\.[0-9]+)")
  set(KINCAL_MATIO_SONAME ${CMAKE_MATCH_1})
else()
  set(KINCAL_MATIO_SONAME libmatio.so.11)  # Debian 12's libmatio11
endif()
target_compile_definitions(kincal_cli PRIVATE KINCAL_MATIO_SONAME="${KINCAL_MATIO_SONAME}")
# kincal report runs the Python package python/kincal (installed to share/kincal/python).
target_compile_definitions(kincal_cli PRIVATE KINCAL_PYTHON_SOURCE_DIR="${PROJECT_SOURCE_DIR}/python")
install(DIRECTORY ${PROJECT_SOURCE_DIR}/python/kincal DESTINATION ${CMAKE_INSTALL_DATADIR}/kincal/python
  PATTERN __pycache__ EXCLUDE)
target_compile_definitions(kincal_cli PRIVATE KINCAL_VERSION="${PROJECT_VERSION}")

# kincal schema: the JSON Schemas of docs/schema/ built into the command line (configure runs again
# when one changes).
set(KINCAL_SCHEMA_TEXT "")
foreach(schema config session touches)
  set(schema_file ${PROJECT_SOURCE_DIR}/docs/schema/${schema}.schema.json)
  file(READ ${schema_file} schema_json)
  string(APPEND KINCAL_SCHEMA_TEXT "    {\"${schema}\", R\"kincal_schema(${schema_json})kincal_schema\"},\n")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${schema_file})
endforeach()
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/schema_data.cpp @ONLY CONTENT
  "// Generated by core/CMakeLists.txt from docs/schema/*.schema.json.\n#include <cstddef>\n\nnamespace kincal::cli {\nstruct SchemaText {\n  const char* name;\n  const char* text;\n};\nextern const SchemaText kSchemas[] = {\n@KINCAL_SCHEMA_TEXT@};\nextern const std::size_t kSchemaCount = sizeof(kSchemas) / sizeof(kSchemas[0]);\n}  // namespace kincal::cli\n")
target_sources(kincal_cli PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/schema_data.cpp)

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
