# add_executable(vessel-datasets ...)
