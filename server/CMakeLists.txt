# server/: the gRPC service over the engine and the store.
add_library(vtim_server_lib STATIC src/server.cc src/terrain_service.cc src/status_map.cc src/sessions.cc
                                   src/token_table.cc src/method_roles.cc src/token_auth.cc
                                   src/transport_security.cc src/text_fields.cc)
target_include_directories(vtim_server_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                           PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(vtim_server_lib PUBLIC vtim_engine vtim_proto
                                      PRIVATE vtim_db gRPC::grpc++_reflection OpenSSL::Crypto)

add_executable(vtim-server src/main.cc)
target_link_libraries(vtim-server PRIVATE vtim_server_lib vtim_cli vtim_db)
set_target_properties(vtim-server PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
