# The solver plugins. Ceres is linked by ceres_lm alone, NLopt by nlopt_simplex alone.
kincal_add_plugin(solver linear_qr SOURCES linear_qr/linear_qr.cpp)
kincal_add_plugin(solver ceres_lm SOURCES ceres_lm/ceres_lm.cpp LIBRARIES Ceres::ceres)
kincal_add_plugin(solver nlopt_simplex SOURCES nlopt_simplex/nlopt_simplex.cpp LIBRARIES NLopt::nlopt)
