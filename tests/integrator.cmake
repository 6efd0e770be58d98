# The posture integrator: angles and sensitivities from a gyro stream (built-in models only).
kincal_add_test(test_integrator SOURCES test_integrator.cpp)
# The error at the ball: Jacobians, covariance and angle noise at impact; the angle-noise model
# against Monte Carlo runs of white noise and bias walk.
kincal_add_test(test_impact_error SOURCES test_impact_error.cpp)
kincal_add_test(test_angle_noise SOURCES test_angle_noise.cpp)
# Saturation repair: clipped rates reconstructed from the return to the zero posture.
kincal_add_test(test_saturation SOURCES test_saturation.cpp)
# The designed protocol: its criterion against central differences, against the thesis rig.
kincal_add_test(test_design SOURCES test_design.cpp)
