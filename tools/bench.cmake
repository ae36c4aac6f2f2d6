# vessel-bench: the benchmarks. Subcommands register themselves (tools/bench_registry.h):
#   table1, stable-dt (tools/bench_table1.cpp, runtime models, issue 4)
#   collision         (tools/bench_collision.cpp, issue 5; FCL is its reference)
#   soak              (tools/bench_soak.cpp, issue 6)
#   haptic            (tools/bench_haptic.cpp, the runtime under a trainer's probe)
if(VESSEL_BUILD_BENCHMARKS)
  add_executable(vessel-bench
    vessel_bench_main.cpp
    bench_table1.cpp
    bench_collision.cpp
    collision_scenes.cpp
    fcl_reference.cpp
    bench_soak.cpp
    bench_haptic.cpp
    bench_aorta.cpp
  )
  get_filename_component(VESSEL_BENCH_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)
  target_compile_definitions(vessel-bench PRIVATE VESSEL_BENCH_SHARED_DATA_DIR="${VESSEL_BENCH_SHARED_DATA_DIR}")
  target_link_libraries(vessel-bench PRIVATE
    vessel_scenes vessel_runtime vessel_datasets vessel_common
    nlohmann_json::nlohmann_json CLI11::CLI11 fcl vessel_warnings)
  if(VESSEL_BUILD_PREP)
    # Preps the aorta for Table 1 and the collision scenes; without prep those are skipped.
    target_link_libraries(vessel-bench PRIVATE vessel_prep)
    target_compile_definitions(vessel-bench PRIVATE VESSEL_BENCH_HAVE_PREP=1)
  endif()
endif()
