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

# Python stubs for client/python, with Debian's protoc and grpc_python_plugin.
find_program(FCMI_GRPC_PYTHON_PLUGIN grpc_python_plugin)
if(FCMI_GRPC_PYTHON_PLUGIN)
  set(FCMI_PYTHON_OUT ${CMAKE_BINARY_DIR}/python)
  add_custom_command(
    OUTPUT ${FCMI_PYTHON_OUT}/fcmi/v1/fcmi_pb2.py ${FCMI_PYTHON_OUT}/fcmi/v1/fcmi_pb2_grpc.py
    COMMAND ${CMAKE_COMMAND} -E make_directory ${FCMI_PYTHON_OUT}
    COMMAND protobuf::protoc -I ${CMAKE_CURRENT_SOURCE_DIR} --python_out=${FCMI_PYTHON_OUT}
      --grpc_out=${FCMI_PYTHON_OUT} --plugin=protoc-gen-grpc=${FCMI_GRPC_PYTHON_PLUGIN}
      ${CMAKE_CURRENT_SOURCE_DIR}/fcmi/v1/fcmi.proto
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fcmi/v1/fcmi.proto
    COMMENT "Python stubs for fcmi.v1")
  add_custom_target(fcmi_python_stubs ALL DEPENDS ${FCMI_PYTHON_OUT}/fcmi/v1/fcmi_pb2.py)
endif()
