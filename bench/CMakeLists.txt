add_executable(fcmi-bench surface_bench.cpp map_state_bench.cpp field_of_view_bench.cpp
  viewpoints_bench.cpp service_bench.cpp
  bench_maps.cpp)
target_link_libraries(fcmi-bench PRIVATE fcmi_core fcmi_io fcmi_support fcmi_server_lib
  benchmark::benchmark)
# The cost model prices the sweep kernel's pieces directly, through the core's internal header.
target_include_directories(fcmi-bench PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
target_compile_definitions(fcmi-bench PRIVATE FCMI_MAPS_DIR="${PROJECT_SOURCE_DIR}/data/maps")

# Every benchmark family once, small and short: a smoke test that the benchmarks still run.
# The real figures come from running build/bin/fcmi-bench without a filter.
if(FCMI_BUILD_TESTS)
  add_test(NAME bench_smoke COMMAND fcmi-bench --benchmark_min_time=0.01
    "--benchmark_filter=Baseline/250/1|Fcmi<.*>/250/|PerPose|StraightRays/250|Incremental/500/|BestHeading/250/|HeadingSurface/250/|Viewpoints/250/|ShippedMap/bucket|ShippedMap/cubicles|UpdateToViewpoints/500|MixedClients/250")
  set_tests_properties(bench_smoke PROPERTIES TIMEOUT 600)
endif()
