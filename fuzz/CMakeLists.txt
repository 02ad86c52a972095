# libFuzzer targets (clang): the map file loaders, the validation of every request and the
# store's reader of SQLite's write-ahead log.
#   CC=clang-14 CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DFCMI_FUZZ=ON \
#     -DFCMI_BUILD_TESTS=OFF -DFCMI_BUILD_BENCH=OFF
#   cmake --build build-fuzz && build-fuzz/bin/npy_fuzz fuzz/corpus/npy -max_total_time=60
foreach(target npy_fuzz map_image_fuzz map_yaml_fuzz)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE fcmi_io fcmi_core)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
foreach(target requests_fuzz write_ahead_log_fuzz)
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE fcmi_server_lib)
  target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
