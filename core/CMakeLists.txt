# The FCMI engine: no network, no file formats, no logging.
add_library(fcmi_core
  src/grid.cpp
  src/params.cpp
  src/thread_pool.cpp
  src/cell_rates.cpp
  src/oracle.cpp
  src/ray_layout.cpp
  src/surface.cpp
  src/surface_kernel.cpp
  src/rate_kernel.cpp
  src/sweep.cpp
  src/incremental_plan.cpp
  src/map_state.cpp
  src/field_of_view.cpp
  src/distance_transform.cpp
  src/fleet_viewpoints.cpp
  src/reference_fcmi.cpp
  src/viewpoints.cpp
  src/simulated_gain.cpp
)
target_include_directories(fcmi_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(fcmi_core PUBLIC Threads::Threads PRIVATE hwy::hwy)
target_include_directories(fcmi_core PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_options(fcmi_core PRIVATE -fno-math-errno)

# Map files and pictures: map_server YAML + images, .npy, PNG heatmaps.
add_subdirectory(io)
