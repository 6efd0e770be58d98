# The shipped models: one source and its header of DH tables (builtin/), one plugin per model.
foreach(model dh12 dh11 dh6 dh4)
  kincal_add_plugin(model ${model} SOURCES builtin/builtin_model.cpp)
  target_compile_definitions(kincal_model_${model} PRIVATE KINCAL_BUILTIN_MODEL=${model})
endforeach()
kincal_add_plugin(model dh_table SOURCES dh_table/dh_table.cpp)
