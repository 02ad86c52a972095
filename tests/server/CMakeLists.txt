fcmi_add_test(server_tests server_test.cpp LIBS fcmi_server_lib fcmi_io)
fcmi_add_test(end_to_end_tests end_to_end_test.cpp LIBS fcmi_proto)
add_dependencies(end_to_end_tests fcmi-server)
