# The posture integrator: angles and sensitivities from a gyro stream (built-in models only).
kincal_add_test(test_integrator SOURCES test_integrator.cpp)
# The error at the ball: Jacobians, covariance and angle noise at impact.
kincal_add_test(test_impact_error SOURCES test_impact_error.cpp)
# Saturation repair: clipped rates reconstructed from the return to the zero posture.
kincal_add_test(test_saturation SOURCES test_saturation.cpp)
# The designed protocol: its criterion against central differences, against the thesis rig.
kincal_add_test(test_design SOURCES test_design.cpp)
