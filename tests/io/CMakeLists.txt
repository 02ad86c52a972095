# Map files, .npy arrays and heatmaps (io_tests), and the fcmi command line (cli_tests).
fcmi_add_test(io_tests
  heatmap_test.cpp
  map_errors_test.cpp
  map_image_test.cpp
  npy_test.cpp
  output_files_test.cpp
  shipped_maps_test.cpp
  test_util.cpp
  LIBS fcmi_io fcmi_core ${STB_LIBRARY} PNG::PNG)
target_include_directories(io_tests PRIVATE ${STB_INCLUDE_DIR})

# Runs the real binary; it links only the shared test utilities, not the libraries it exercises.
fcmi_add_test(cli_tests
  cli_test.cpp
  test_util.cpp
  LIBS ${STB_LIBRARY} PNG::PNG)
target_include_directories(cli_tests PRIVATE ${STB_INCLUDE_DIR})
add_dependencies(cli_tests fcmi)

# The container files, read (no Docker engine is needed).
fcmi_add_test(container_files_tests container_files_test.cpp test_util.cpp
  LIBS yaml-cpp ${STB_LIBRARY} PNG::PNG)
target_include_directories(container_files_tests PRIVATE ${STB_INCLUDE_DIR})

# OutputSet when memory runs out. It replaces operator new, which the sanitizers also replace.
if(NOT FCMI_SANITIZE)
  fcmi_add_test(output_alloc_tests output_alloc_test.cpp test_util.cpp
    LIBS fcmi_io ${STB_LIBRARY} PNG::PNG)
  target_include_directories(output_alloc_tests PRIVATE ${STB_INCLUDE_DIR})
endif()

# OutputSet's syncs to disk, watched and failed through a replaced fsync.
fcmi_add_test(output_sync_tests output_sync_test.cpp test_util.cpp
  LIBS fcmi_io ${STB_LIBRARY} PNG::PNG)
target_include_directories(output_sync_tests PRIVATE ${STB_INCLUDE_DIR})
