cmake_minimum_required(VERSION 3.25)
project(fcmi VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(FCMI_BUILD_TESTS "Build the test suite" ON)
option(FCMI_BUILD_BENCH "Build the benchmarks" ON)

# Portable by default: no -march=native. SIMD width is chosen at run time.
add_compile_options(-Wall -Wextra -Wpedantic)

# libFuzzer targets (fuzz/): every library is instrumented for coverage, with ASan and UBSan.
option(FCMI_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
if(FCMI_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Sanitized builds for the test suite: "address,undefined" or "thread" (see CMakePresets.json).
set(FCMI_SANITIZE "" CACHE STRING "Sanitizers to build with, as for -fsanitize=")
if(FCMI_SANITIZE)
  add_compile_options(-fsanitize=${FCMI_SANITIZE} -fno-omit-frame-pointer
    -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${FCMI_SANITIZE})
endif()

find_package(Threads REQUIRED)
find_package(hwy REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(PNG REQUIRED)
find_package(CLI11 QUIET)
find_package(spdlog REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_path(STB_INCLUDE_DIR stb/stb_image.h REQUIRED)
find_library(STB_LIBRARY stb REQUIRED)

# Process measurements shared by the benchmark and the tests.
add_library(fcmi_support INTERFACE)
target_include_directories(fcmi_support INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_link_libraries(fcmi_support INTERFACE fcmi_core)  # number_options.hpp: NumberText

add_subdirectory(core)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(client)

if(FCMI_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(FCMI_FUZZ)
  add_subdirectory(fuzz)
endif()
if(FCMI_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
