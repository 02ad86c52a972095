fcmi_add_test(server_tests server_test.cpp LIBS fcmi_server_lib fcmi_io)
