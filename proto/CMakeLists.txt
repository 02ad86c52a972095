# The versioned public API (fcmi.v1) arrives with the service. The toolchain is
# already found at the top level; this checks that code generation works.
add_library(fcmi_proto_probe STATIC ${CMAKE_CURRENT_SOURCE_DIR}/probe/fcmi/v1/probe.proto)
protobuf_generate(TARGET fcmi_proto_probe LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}/probe
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET fcmi_proto_probe LANGUAGE grpc
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}/probe
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(fcmi_proto_probe PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(fcmi_proto_probe PUBLIC protobuf::libprotobuf gRPC::grpc++)
