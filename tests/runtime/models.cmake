# vessel_add_test(...)
