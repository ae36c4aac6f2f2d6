# sources: target_sources(vessel_runtime PRIVATE ...)
