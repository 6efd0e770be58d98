# Sensor plugins: virtual_subject (simulated sessions with truth), gyro_adc (raw ADC recordings),
# file_replay (joint-angle tables from CSV and HDF5). HDF5 is linked into file_replay alone.
kincal_add_plugin(sensor virtual_subject SOURCES virtual_subject/virtual_subject.cpp virtual_subject/profile.cpp
                  virtual_subject/plan.cpp virtual_subject/generate.cpp virtual_subject/files.cpp)
kincal_add_plugin(sensor gyro_adc SOURCES gyro_adc/gyro_adc.cpp)
kincal_add_plugin(sensor file_replay SOURCES file_replay/file_replay.cpp LIBRARIES ${HDF5_C_LIBRARIES})
target_include_directories(kincal_sensor_file_replay SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(kincal_sensor_file_replay PRIVATE ${HDF5_C_DEFINITIONS})
