# kincal_add_plugin(KIND NAME SOURCES... [LIBRARIES libs...] [OUTPUT_DIR dir] [NO_INSTALL])
# Builds libkincal_<KIND>_<NAME>.so against the kincal core, with hidden visibility.
function(kincal_add_plugin kind name)
  cmake_parse_arguments(ARG "NO_INSTALL" "OUTPUT_DIR" "SOURCES;LIBRARIES" ${ARGN})
  set(target kincal_${kind}_${name})
  add_library(${target} MODULE ${ARG_SOURCES} ${ARG_UNPARSED_ARGUMENTS})
  if(TARGET kincal::core)
    target_link_libraries(${target} PRIVATE kincal::core ${ARG_LIBRARIES})
  else()
    target_link_libraries(${target} PRIVATE kincal ${ARG_LIBRARIES})
  endif()
  if(TARGET kincal_warnings)
    target_link_libraries(${target} PRIVATE kincal_warnings)
  endif()
  if(NOT ARG_OUTPUT_DIR)
    if(DEFINED KINCAL_PLUGIN_OUTPUT_DIR)
      set(ARG_OUTPUT_DIR ${KINCAL_PLUGIN_OUTPUT_DIR})
    else()
      set(ARG_OUTPUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
    endif()
  endif()
  set_target_properties(${target} PROPERTIES
    PREFIX "lib"
    OUTPUT_NAME kincal_${kind}_${name}
    LIBRARY_OUTPUT_DIRECTORY ${ARG_OUTPUT_DIR}
    INSTALL_RPATH "$ORIGIN/../.."
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON)
  target_compile_definitions(${target} PRIVATE BOOST_DLL_USE_STD_FS)
  if(NOT ARG_NO_INSTALL AND DEFINED KINCAL_INSTALL_PLUGIN_DIR)
    install(TARGETS ${target} LIBRARY DESTINATION ${KINCAL_INSTALL_PLUGIN_DIR})
    if(TARGET kincal)  # the core built here, not an installed package's imported kincal::core
      # In kincal's own tree: linked with the build tree's RPATH (plugins/ -> lib/) and the
      # installed one (lib/kincal/plugins/ -> lib/) together, so that no padded build RPATH
      # (core/CMakeLists.txt) has the loader search the current directory.
      set_target_properties(${target} PROPERTIES BUILD_WITH_INSTALL_RPATH ON INSTALL_RPATH "$ORIGIN/../lib;$ORIGIN/../..")
    endif()
  endif()
endfunction()
