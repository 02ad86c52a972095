fcmi_add_test(server_tests server_test.cpp security_test.cpp deadline_timer_test.cpp
  cell_work_gate_test.cpp LIBS fcmi_server_lib fcmi_io
  fcmi_support)
fcmi_add_test(registry_tests registry_concurrency_test.cpp LIBS fcmi_server_lib)
# A refresh when memory runs out. It replaces operator new, which the sanitizers also replace.
if(NOT FCMI_SANITIZE)
  fcmi_add_test(refresh_alloc_tests refresh_alloc_test.cpp LIBS fcmi_server_lib)
endif()
fcmi_add_test(store_log_tests write_ahead_log_test.cpp LIBS fcmi_server_lib)
fcmi_add_test(end_to_end_tests end_to_end_test.cpp LIBS fcmi_proto)
add_dependencies(end_to_end_tests fcmi-server)
fcmi_add_test(data_directory_tests data_directory_test.cpp LIBS fcmi_proto)
add_dependencies(data_directory_tests fcmi-server)
fcmi_add_test(client_tests client_test.cpp ../io/test_util.cpp
  LIBS fcmi_proto fcmi_io ${STB_LIBRARY} PNG::PNG)
target_include_directories(client_tests PRIVATE ${STB_INCLUDE_DIR})
add_dependencies(client_tests fcmi fcmi-server)

# The Python example needs Debian's python3 with grpcio, protobuf and numpy.
find_program(FCMI_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(FCMI_PYTHON3 AND TARGET fcmi_python_stubs)
  fcmi_add_test(python_client_tests python_client_test.cpp ../io/test_util.cpp
    LIBS fcmi_proto ${STB_LIBRARY} PNG::PNG)
  target_compile_definitions(python_client_tests PRIVATE
    FCMI_PYTHON="${FCMI_PYTHON3}"
    FCMI_PYTHON_STUBS="${CMAKE_BINARY_DIR}/python"
    FCMI_PYTHON_EXAMPLE="${PROJECT_SOURCE_DIR}/client/python/fcmi_example.py")
  add_dependencies(python_client_tests fcmi-server fcmi_python_stubs)
endif()

fcmi_add_test(load_tests load_test.cpp ../io/test_util.cpp LIBS fcmi_proto ${STB_LIBRARY} PNG::PNG)
add_dependencies(load_tests fcmi-server)
