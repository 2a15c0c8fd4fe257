# The wire API: C++ messages and gRPC stubs generated from proto/dmask/v1/*.proto.
set(DMASK_PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/dmask/v1/dmask.proto)
set(DMASK_PROTO_OUT ${PROJECT_BINARY_DIR}/generated)
set(DMASK_PROTO_SRCS ${DMASK_PROTO_OUT}/dmask/v1/dmask.pb.cc ${DMASK_PROTO_OUT}/dmask/v1/dmask.grpc.pb.cc)
set(DMASK_PROTO_HDRS ${DMASK_PROTO_OUT}/dmask/v1/dmask.pb.h ${DMASK_PROTO_OUT}/dmask/v1/dmask.grpc.pb.h)
add_custom_command(
  OUTPUT ${DMASK_PROTO_SRCS} ${DMASK_PROTO_HDRS}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${DMASK_PROTO_OUT}
  COMMAND protobuf::protoc
    --proto_path=${CMAKE_CURRENT_SOURCE_DIR} --cpp_out=${DMASK_PROTO_OUT}
    --grpc_out=${DMASK_PROTO_OUT} --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
    ${DMASK_PROTOS}
  DEPENDS ${DMASK_PROTOS}
  COMMENT "Generating C++ from dmask.proto")
# Generated code is not ours: no -Werror, and its headers come in as SYSTEM.
add_library(dmask_proto STATIC ${DMASK_PROTO_SRCS})
target_include_directories(dmask_proto SYSTEM PUBLIC ${DMASK_PROTO_OUT})
target_link_libraries(dmask_proto PUBLIC gRPC::grpc++ protobuf::libprotobuf)

# Python modules for the Python client (client/python), generated the same way.
set(DMASK_PYTHON_OUT ${PROJECT_BINARY_DIR}/python)
add_custom_command(
  OUTPUT ${DMASK_PYTHON_OUT}/dmask/v1/dmask_pb2.py ${DMASK_PYTHON_OUT}/dmask/v1/dmask_pb2_grpc.py
  COMMAND ${CMAKE_COMMAND} -E make_directory ${DMASK_PYTHON_OUT}
  COMMAND protobuf::protoc
    --proto_path=${CMAKE_CURRENT_SOURCE_DIR} --python_out=${DMASK_PYTHON_OUT}
    --grpc_python_out=${DMASK_PYTHON_OUT}
    --plugin=protoc-gen-grpc_python=$<TARGET_FILE:gRPC::grpc_python_plugin>
    ${DMASK_PROTOS}
  DEPENDS ${DMASK_PROTOS}
  COMMENT "Generating Python from dmask.proto")
add_custom_target(dmask_python_proto ALL
  DEPENDS ${DMASK_PYTHON_OUT}/dmask/v1/dmask_pb2.py ${DMASK_PYTHON_OUT}/dmask/v1/dmask_pb2_grpc.py)
