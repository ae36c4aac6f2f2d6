# sources of this stage group: target_sources(vessel_prep PRIVATE ...)
