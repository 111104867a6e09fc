# proto/: the public API. C++ stubs for the server and tests, Python stubs for the
# example client (protoc --python_out and grpc_python_plugin, into build/python).
set(VTIM_PROTO ${CMAKE_CURRENT_SOURCE_DIR}/vtim/v1/terrain.proto)
set(GEN ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(VTIM_PYTHON_OUT ${CMAKE_BINARY_DIR}/python CACHE INTERNAL "Python stubs")
file(MAKE_DIRECTORY ${GEN} ${VTIM_PYTHON_OUT})
set(CPP_OUT ${GEN}/vtim/v1/terrain.pb.cc ${GEN}/vtim/v1/terrain.pb.h
            ${GEN}/vtim/v1/terrain.grpc.pb.cc ${GEN}/vtim/v1/terrain.grpc.pb.h)
# The C++ stubs come from a copy whose string fields are bytes (cmake/wire_copy.cmake
# says why): the same wire format and the same C++ accessors.
set(WIRE ${CMAKE_CURRENT_BINARY_DIR}/wire)
add_custom_command(
  OUTPUT ${WIRE}/vtim/v1/terrain.proto
  COMMAND ${CMAKE_COMMAND} -E make_directory ${WIRE}/vtim/v1
  COMMAND ${CMAKE_COMMAND} -DIN=${VTIM_PROTO} -DOUT=${WIRE}/vtim/v1/terrain.proto
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/wire_copy.cmake
  DEPENDS ${VTIM_PROTO} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/wire_copy.cmake
  COMMENT "vtim/v1/terrain.proto: the C++ stubs' copy (strings as bytes)")
add_custom_command(
  OUTPUT ${CPP_OUT}
  COMMAND ${VTIM_PROTOC} -I ${WIRE} --cpp_out=${GEN} --grpc_out=${GEN}
          --plugin=protoc-gen-grpc=${VTIM_GRPC_CPP_PLUGIN} ${WIRE}/vtim/v1/terrain.proto
  DEPENDS ${WIRE}/vtim/v1/terrain.proto
  COMMENT "protoc: C++ stubs for vtim/v1/terrain.proto")
add_custom_command(
  OUTPUT ${VTIM_PYTHON_OUT}/vtim/v1/terrain_pb2.py ${VTIM_PYTHON_OUT}/vtim/v1/terrain_pb2_grpc.py
  COMMAND ${VTIM_PROTOC} -I ${CMAKE_CURRENT_SOURCE_DIR} --python_out=${VTIM_PYTHON_OUT} --grpc_out=${VTIM_PYTHON_OUT}
          --plugin=protoc-gen-grpc=${VTIM_GRPC_PYTHON_PLUGIN} ${VTIM_PROTO}
  COMMAND ${CMAKE_COMMAND} -E touch ${VTIM_PYTHON_OUT}/vtim/__init__.py ${VTIM_PYTHON_OUT}/vtim/v1/__init__.py
  DEPENDS ${VTIM_PROTO}
  COMMENT "protoc: Python stubs for vtim/v1/terrain.proto")
add_custom_target(vtim_proto_python ALL DEPENDS ${VTIM_PYTHON_OUT}/vtim/v1/terrain_pb2_grpc.py)

add_library(vtim_proto STATIC ${CPP_OUT})
target_include_directories(vtim_proto PUBLIC ${GEN})
target_link_libraries(vtim_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
