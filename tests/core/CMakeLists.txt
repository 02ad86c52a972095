fcmi_add_test(core_tests
  grid_test.cpp
  recursion_test.cpp
  line_recursion_test.cpp
  oracle_test.cpp
  layout_test.cpp
  surface_test.cpp
  accuracy_test.cpp
  simulated_gain_test.cpp
  thread_pool_test.cpp
  map_state_test.cpp
  field_of_view_test.cpp
  viewpoints_test.cpp
  rates_test.cpp
  straight_sweep_test.cpp
  LIBS fcmi_core fcmi_io fcmi_support)
# The SIMD kernels are internal to the core; their tests read their headers.
target_include_directories(core_tests PRIVATE ${PROJECT_SOURCE_DIR}/core/src)
