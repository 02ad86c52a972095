# The fcmi command-line tool: subcommands against a server, and offline computation.
add_executable(fcmi
  src/compute_command.cpp
  src/json_writer.cpp
  src/main.cpp
  src/named_outputs.cpp
  src/progress_bar.cpp
  src/report.cpp
  src/remote.cpp
  src/remote_format.cpp
  src/upload.cpp
  src/surface_fetch.cpp
  src/viewpoint_request.cpp
  src/health_command.cpp
  src/info_command.cpp
  src/map_commands.cpp
  src/create_command.cpp
  src/update_command.cpp
  src/surface_command.cpp
  src/viewpoints_command.cpp
  src/eval_command.cpp
  src/watch_command.cpp
)
target_link_libraries(fcmi PRIVATE fcmi_io fcmi_core fcmi_proto fcmi_support)
if(TARGET CLI11::CLI11)
  target_link_libraries(fcmi PRIVATE CLI11::CLI11)
endif()
target_compile_definitions(fcmi PRIVATE FCMI_VERSION="${PROJECT_VERSION}")
