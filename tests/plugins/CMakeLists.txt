# Tiny plugins built only for the loader's tests, each case in a folder of its own.
set(case_dir ${CMAKE_BINARY_DIR}/test_plugins)
add_custom_target(kincal_test_plugins)

function(kincal_test_plugin case kind name source)
  kincal_add_plugin(${kind} ${name} SOURCES ${source} OUTPUT_DIR ${case_dir}/${case} NO_INSTALL)
  target_compile_definitions(kincal_${kind}_${name} PRIVATE ${ARGN})
  add_dependencies(kincal_test_plugins kincal_${kind}_${name})
endfunction()

kincal_test_plugin(good model test_good tiny_plugin.cpp TINY_NAME="test_good")
kincal_test_plugin(api model test_api tiny_plugin.cpp TINY_NAME="test_api" TINY_API_VERSION=999)
kincal_test_plugin(size model test_size tiny_plugin.cpp TINY_NAME="test_size" TINY_INFO_SIZE=8)
kincal_test_plugin(alias model test_alias tiny_plugin.cpp TINY_NAME="test_alias" TINY_NO_CREATE=1)
kincal_test_plugin(duplicate model test_dup_a tiny_plugin.cpp TINY_NAME="dh6")
kincal_test_plugin(kind model test_kind tiny_plugin.cpp TINY_NAME="test_kind" TINY_KIND="solver")
kincal_test_plugin(class model test_class tiny_plugin.cpp TINY_NAME="test_class" TINY_NOT_A_MODEL=1)
# Not a shared library at all, though named like a plugin.
file(MAKE_DIRECTORY ${case_dir}/text)
file(WRITE ${case_dir}/text/libkincal_model_text.so "this is a text file, not a library\n")
