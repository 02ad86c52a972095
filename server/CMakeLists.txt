# fcmi-server adapts core/ to the fcmi.v1 protocol: handlers, map registry, compute thread and
# the durable store.
find_package(SQLite3 REQUIRED)
find_package(prometheus-cpp CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(OpenSSL REQUIRED)
add_library(fcmi_server_lib STATIC
  src/call_slots.cpp
  src/convert.cpp
  src/deadline_timer.cpp
  src/compute_scheduler.cpp
  src/map_registry.cpp
  src/stalled_writes.cpp
  src/store.cpp
  src/write_ahead_log.cpp
  src/fcmi_server.cpp
  src/metrics.cpp
  src/access.cpp
  src/tls_files.cpp
  src/handlers/common.cpp
  src/handlers/apply_update.cpp
  src/handlers/create_map.cpp
  src/handlers/get_map.cpp
  src/handlers/list_maps.cpp
  src/handlers/delete_map.cpp
  src/handlers/update_map.cpp
  src/handlers/stream_updates.cpp
  src/handlers/get_surface.cpp
  src/handlers/get_viewpoints.cpp
  src/handlers/evaluate_poses.cpp
  src/handlers/watch.cpp
  src/handlers/get_server_info.cpp
)
# The release GetServerInfo and --version report.
target_compile_definitions(fcmi_server_lib PUBLIC FCMI_VERSION="${PROJECT_VERSION}")
target_include_directories(fcmi_server_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src
  ${CMAKE_CURRENT_SOURCE_DIR}/src/handlers)
target_link_libraries(fcmi_server_lib PUBLIC fcmi_core fcmi_proto gRPC::grpc++
  gRPC::grpc++_reflection spdlog::spdlog SQLite::SQLite3 prometheus-cpp::pull
  ZLIB::ZLIB OpenSSL::Crypto)

add_executable(fcmi-server src/main.cpp)
target_link_libraries(fcmi-server PRIVATE fcmi_server_lib fcmi_support CLI11::CLI11)
