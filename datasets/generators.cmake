# target_sources(vessel_datasets PRIVATE ...)
