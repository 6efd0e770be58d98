# Solver plugins arrive with the estimation issue.
