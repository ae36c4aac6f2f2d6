# add_executable(vessel-bench ...)
