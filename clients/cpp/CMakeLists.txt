# clients/cpp: libvtim_client, the C++ client library (docs/API.md, "C++:
# libvtim_client"), shared and static, installed with a CMake package and a pkg-config file:
#   cmake --install build --prefix PREFIX --component vtim_client
# Its headers need only the standard library (and vtim/base/status.h, installed with
# them); the generated protobuf code is compiled into the library.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(VTIM_CLIENT_GEN ${PROJECT_BINARY_DIR}/proto/gen)
set(VTIM_CLIENT_PROTO_SOURCES ${VTIM_CLIENT_GEN}/vtim/v1/terrain.pb.cc ${VTIM_CLIENT_GEN}/vtim/v1/terrain.grpc.pb.cc)
set_source_files_properties(${VTIM_CLIENT_PROTO_SOURCES} PROPERTIES GENERATED ON)

add_library(vtim_client_objects OBJECT src/client.cc src/session.cc src/convert.cc src/grpc_status.cc
                                       ${VTIM_CLIENT_PROTO_SOURCES})
add_dependencies(vtim_client_objects vtim_proto)  # the rule that generates the sources is there
set_target_properties(vtim_client_objects PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden
                                                     VISIBILITY_INLINES_HIDDEN ON)
target_compile_definitions(vtim_client_objects PRIVATE VTIM_CLIENT_BUILDING)
target_include_directories(vtim_client_objects PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                                      ${PROJECT_SOURCE_DIR}/mechanics/include
                                               PRIVATE ${VTIM_CLIENT_GEN})
target_link_libraries(vtim_client_objects PRIVATE protobuf::libprotobuf gRPC::grpc++)

set(VTIM_CLIENT_PUBLIC_INCLUDES $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/mechanics/include>
                                $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
add_library(vtim_client SHARED $<TARGET_OBJECTS:vtim_client_objects>)
add_library(vtim_client_static STATIC $<TARGET_OBJECTS:vtim_client_objects>)
foreach(t vtim_client vtim_client_static)
  target_include_directories(${t} INTERFACE ${VTIM_CLIENT_PUBLIC_INCLUDES})
  target_link_libraries(${t} PRIVATE protobuf::libprotobuf gRPC::grpc++ Threads::Threads)
  target_compile_features(${t} INTERFACE cxx_std_17)
endforeach()
set_target_properties(vtim_client PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR}
                                             LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib EXPORT_NAME vtim_client)
set_target_properties(vtim_client_static PROPERTIES OUTPUT_NAME vtim_client ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib
                                                    EXPORT_NAME vtim_client_static)
add_library(vtim_client::vtim_client ALIAS vtim_client)
add_library(vtim_client::vtim_client_static ALIAS vtim_client_static)

# --- install: headers, libraries, the CMake package and the pkg-config file -------
set(C vtim_client)
install(FILES include/vtim/client/client.h include/vtim/client/types.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/vtim/client COMPONENT ${C})
install(FILES ${PROJECT_SOURCE_DIR}/mechanics/include/vtim/base/status.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/vtim/base COMPONENT ${C})
install(TARGETS vtim_client EXPORT vtim_client_shared
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT ${C})
install(TARGETS vtim_client_static EXPORT vtim_client_static
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT ${C})
set(VTIM_CLIENT_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/vtim_client)
install(EXPORT vtim_client_shared FILE vtim_clientTargets.cmake NAMESPACE vtim_client::
        DESTINATION ${VTIM_CLIENT_CMAKE_DIR} COMPONENT ${C})
install(EXPORT vtim_client_static FILE vtim_clientStaticTargets.cmake NAMESPACE vtim_client::
        DESTINATION ${VTIM_CLIENT_CMAKE_DIR} COMPONENT ${C})
configure_package_config_file(vtim_clientConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/vtim_clientConfig.cmake
                              INSTALL_DESTINATION ${VTIM_CLIENT_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/vtim_clientConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/vtim_clientConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/vtim_clientConfigVersion.cmake
        DESTINATION ${VTIM_CLIENT_CMAKE_DIR} COMPONENT ${C})
# prefix from the .pc file's own folder, so that the package can be moved (--prefix at install).
file(RELATIVE_PATH VTIM_CLIENT_PC_TO_PREFIX /p/${CMAKE_INSTALL_LIBDIR}/pkgconfig /p)
configure_file(vtim_client.pc.in ${CMAKE_CURRENT_BINARY_DIR}/vtim_client.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/vtim_client.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT ${C})
