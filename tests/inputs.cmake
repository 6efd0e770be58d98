# Bounded inputs: the file reader, the JSON parser's limits, the checked conversions.
kincal_add_test(test_inputs SOURCES test_inputs.cpp)
