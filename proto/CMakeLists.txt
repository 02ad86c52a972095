# The versioned public API, fcmi.v1: C++ messages and gRPC stubs generated from the .proto.
# grpc/health/v1/health.proto gives clients the standard health check's stubs.
set(FCMI_PROTO_FILES ${CMAKE_CURRENT_SOURCE_DIR}/fcmi/v1/fcmi.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/grpc/health/v1/health.proto)
add_library(fcmi_proto STATIC ${FCMI_PROTO_FILES})
protobuf_generate(TARGET fcmi_proto LANGUAGE cpp
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
protobuf_generate(TARGET fcmi_proto LANGUAGE grpc
  GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc
  PLUGIN "protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>"
  IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(fcmi_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(fcmi_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
# Generated code is not ours to lint or warn about.
target_compile_options(fcmi_proto PRIVATE -w)
