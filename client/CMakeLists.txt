# The fcmi command-line tool: offline computation now, server subcommands later.
add_executable(fcmi
  src/compute_command.cpp
  src/json_writer.cpp
  src/main.cpp
  src/progress_bar.cpp
  src/report.cpp
  src/validators.cpp
)
target_link_libraries(fcmi PRIVATE fcmi_io fcmi_core)
if(TARGET CLI11::CLI11)
  target_link_libraries(fcmi PRIVATE CLI11::CLI11)
endif()
target_compile_definitions(fcmi PRIVATE FCMI_VERSION="${PROJECT_VERSION}")
