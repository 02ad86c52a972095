add_executable(fcmi-bench surface_bench.cpp map_state_bench.cpp field_of_view_bench.cpp
  bench_maps.cpp)
target_link_libraries(fcmi-bench PRIVATE fcmi_core fcmi_io fcmi_support benchmark::benchmark)
target_compile_definitions(fcmi-bench PRIVATE FCMI_MAPS_DIR="${PROJECT_SOURCE_DIR}/data/maps")
