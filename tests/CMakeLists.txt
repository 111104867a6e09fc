# tests/: GoogleTest suites, one executable per part, on real files and a real
# server on loopback. GPU tests skip with a message where no device is present.
set(VTIM_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" CACHE PATH "Real terrain files for tests")

function(vtim_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE VTIM_SHARED_DATA_DIR="${VTIM_SHARED_DATA_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

vtim_test(mechanics_test SOURCES mechanics/bicubic_test.cc mechanics/nurbs_test.cc mechanics/tile_codec_test.cc
          mechanics/soil_parameters_test.cc mechanics/subsoil_stress_test.cc mechanics/compaction_test.cc
          mechanics/soil_step_test.cc mechanics/cluster_hierarchy_test.cc mechanics/tire_test.cc mechanics/quote_test.cc
          mechanics/road_test.cc mechanics/thread_pool_test.cc LIBS vtim_mechanics)
vtim_test(cache_test SOURCES cache/tile_hash_test.cc cache/range_allocator_test.cc cache/cpu_engine_test.cc
          cache/soil_engine_test.cc cache/road_query_test.cc LIBS vtim_cache)

if(NOT VTIM_DEVICE_ONLY)
  vtim_test(db_test SOURCES db/store_test.cc LIBS vtim_db vtim_cache SQLite::SQLite3)
  vtim_test(soil_mass_test SOURCES cache/soil_mass_test.cc LIBS vtim_db vtim_cache)
  vtim_test(checkpoint_test SOURCES cache/checkpoint_test.cc LIBS vtim_db vtim_cache SQLite::SQLite3)
  vtim_test(import_test SOURCES import/import_test.cc import/crg_import_test.cc import/crg_damaged_file_test.cc
                                    import/soil_map_import_test.cc import/crg_evaluation_test.cc
                                    import/dem_geometry_test.cc import/copy_test.cc
            LIBS vtim_import_lib vtim_server_lib vtim_proto vtim_cache GDAL::GDAL SQLite::SQLite3)
  # The tests' own folder by an absolute path (__FILE__ may be relative: ccache's base_dir).
  target_compile_definitions(import_test PRIVATE VTIM_IMPORT_BIN="$<TARGET_FILE:vtim-import>"
                                                 VTIM_INSPECT_BIN="$<TARGET_FILE:vtim-inspect>"
                                                 VTIM_TESTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  add_dependencies(import_test vtim-import vtim-inspect)
  vtim_test(server_test SOURCES server/server_test.cc server/session_test.cc server/bad_request_test.cc
                                    server/admission_test.cc server/memory_budget_test.cc
            LIBS vtim_server_lib vtim_import_lib vtim_proto)

  add_test(NAME python_query_line_example
           COMMAND ${VTIM_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python/query_line_test.py
                   --bin ${CMAKE_BINARY_DIR}/bin --package ${PROJECT_SOURCE_DIR}/clients/python
                   --example ${PROJECT_SOURCE_DIR}/tools/python/vtim_query_line.py)
  set_tests_properties(python_query_line_example PROPERTIES TIMEOUT 180)
  # The vtim package (clients/python) in a fresh virtual environment, on a real server.
  add_test(NAME python_client_package
           COMMAND ${VTIM_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python/client_package_test.py
                   --bin ${CMAKE_BINARY_DIR}/bin --package ${PROJECT_SOURCE_DIR}/clients/python
                   --tools ${PROJECT_SOURCE_DIR}/tools/python
                   --gully ${VTIM_SHARED_DATA_DIR}/dem/west_bijou_gully.asc)
  set_tests_properties(python_client_package PROPERTIES TIMEOUT 300)
endif()

if(NOT VTIM_DEVICE_ONLY)
  vtim_test(lab_test SOURCES lab/lab_test.cc LIBS vtim_lab_lib)
  target_compile_definitions(lab_test PRIVATE VTIM_LAB_BIN="$<TARGET_FILE:vtim-lab>")
  add_dependencies(lab_test vtim-lab)
endif()

if(NOT VTIM_DEVICE_ONLY)
  vtim_test(crash_test SOURCES server/crash_test.cc server/one_writer_test.cc server/exactly_once_test.cc
                                   server/pg_server_test.cc
            LIBS vtim_server_lib vtim_import_lib vtim_proto SQLite::SQLite3)
  target_compile_definitions(crash_test PRIVATE VTIM_SERVER_BIN="$<TARGET_FILE:vtim-server>"
                                                VTIM_IMPORT_BIN="$<TARGET_FILE:vtim-import>")
  add_dependencies(crash_test vtim-server vtim-import)
  # Several servers on one PostgreSQL terrain (issue 17): refusals, ownership moving,
  # a kill -9 mid-drive against the same drives through one server.
  vtim_test(multiserver_test SOURCES server/multiserver_test.cc LIBS vtim_server_lib vtim_import_lib vtim_proto)
  target_compile_definitions(multiserver_test PRIVATE VTIM_SERVER_BIN="$<TARGET_FILE:vtim-server>"
                                                      VTIM_IMPORT_BIN="$<TARGET_FILE:vtim-import>"
                                                      VTIM_DEBIAN_PYTHON="${VTIM_DEBIAN_PYTHON}"
                                                      VTIM_TESTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
                                                      VTIM_PYTHON_PACKAGE="${PROJECT_SOURCE_DIR}/clients/python")
  add_dependencies(multiserver_test vtim-server vtim-import vtim-drive vtim-inspect)
  vtim_test(security_test SOURCES server/security_test.cc LIBS vtim_server_lib vtim_import_lib vtim_proto)
  target_compile_definitions(security_test PRIVATE VTIM_SERVER_BIN="$<TARGET_FILE:vtim-server>")
  add_dependencies(security_test vtim-server)

  # Faults on a real server process: the crash harness (50 kills), disk trouble, clients
  # that fail, restarts. A simulator process of its own for the test that kills one.
  add_executable(vtim_test_stream_client server/stream_client_main.cc)
  target_include_directories(vtim_test_stream_client PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(vtim_test_stream_client PRIVATE vtim_import_lib vtim_proto)
  vtim_test(fault_test SOURCES server/crash_harness_test.cc server/disk_fault_test.cc server/client_fault_test.cc
            LIBS vtim_server_lib vtim_import_lib vtim_proto SQLite::SQLite3)
  target_compile_definitions(fault_test PRIVATE VTIM_SERVER_BIN="$<TARGET_FILE:vtim-server>"
                                                VTIM_STREAM_CLIENT_BIN="$<TARGET_FILE:vtim_test_stream_client>")
  add_dependencies(fault_test vtim-server vtim_test_stream_client)
endif()

if(NOT VTIM_DEVICE_ONLY)
  vtim_test(inspect_test SOURCES inspect/inspect_fixture.cc inspect/summary_test.cc inspect/map_test.cc inspect/export_test.cc
                                    inspect/serving_test.cc inspect/render_test.cc
            LIBS vtim_inspect_lib vtim_server_lib vtim_import_lib vtim_cache vtim_proto SQLite::SQLite3 PNG::PNG GDAL::GDAL
                 nlohmann_json::nlohmann_json)
  target_compile_definitions(inspect_test PRIVATE VTIM_INSPECT_BIN="$<TARGET_FILE:vtim-inspect>")
  add_dependencies(inspect_test vtim-inspect)
endif()

if(NOT VTIM_DEVICE_ONLY)
  include(fuzz/fuzz_tests.cmake)  # libFuzzer targets, built with clang by tools/fuzz.sh
endif()

# GPU tests: built wherever nvcc is found, they skip with a message without a device.
if(VTIM_HAVE_CUDA)
  vtim_test(gpu_test SOURCES gpu/soil_step_gpu_test.cc gpu/cuda_engine_test.cc gpu/device_cache_test.cc
                     gpu/tire_gpu_test.cc LIBS vtim_cuda vtim_engine)
endif()

if(NOT VTIM_DEVICE_ONLY)
  # vtim-drive against a real vtim-server process; the test reads the car preset and the
  # passenger-car tire to know what equilibrium to expect.
  vtim_test(drive_test SOURCES drive/drive_test.cc LIBS vtim_drive_lib vtim_import_lib vtim_proto vtim_mechanics)
  target_compile_definitions(drive_test PRIVATE VTIM_SERVER_BIN="$<TARGET_FILE:vtim-server>"
                                                VTIM_DRIVE_BIN="$<TARGET_FILE:vtim-drive>")
  add_dependencies(drive_test vtim-server vtim-drive)
endif()

if(NOT VTIM_DEVICE_ONLY)
  # libvtim_client (the shared library, as a simulator links it) against a real server.
  vtim_test(client_test SOURCES clients/client_test.cc LIBS vtim_client vtim_import_lib)
  target_compile_definitions(client_test PRIVATE VTIM_SERVER_BIN="$<TARGET_FILE:vtim-server>")
  add_dependencies(client_test vtim-server)
endif()
if(NOT VTIM_DEVICE_ONLY)
  # The installed package (CMake and pkg-config), examples/cpp built out of tree on it,
  # and the own-tire examples in C++ and Python, on real servers.
  add_test(NAME client_installed_package
           COMMAND ${VTIM_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/clients/installed_package_test.py
                   --build ${CMAKE_BINARY_DIR} --source ${PROJECT_SOURCE_DIR})
  set_tests_properties(client_installed_package PROPERTIES TIMEOUT 600)
endif()
if(NOT VTIM_DEVICE_ONLY)
  # vtim-inspect serve (the live web view) in headless Chromium during a drive; the
  # screenshot is docs/images/vtim-inspect-serve.png's source.
  add_test(NAME inspect_web_view
           COMMAND ${VTIM_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/inspect/web_view_test.py
                   --bin ${CMAKE_BINARY_DIR}/bin --support ${CMAKE_CURRENT_SOURCE_DIR}/python
                   --screenshot ${CMAKE_CURRENT_BINARY_DIR}/vtim-inspect-serve.png)
  set_tests_properties(inspect_web_view PROPERTIES TIMEOUT 600)
endif()
if(NOT VTIM_DEVICE_ONLY)
  # The command-line manners of every program (tools/cli/): the real binaries.
  vtim_test(cli_test SOURCES cli/command_line_test.cc LIBS vtim_cli)
  target_compile_definitions(cli_test PRIVATE VTIM_IMPORT_BIN="$<TARGET_FILE:vtim-import>"
                                              VTIM_INSPECT_BIN="$<TARGET_FILE:vtim-inspect>"
                                              VTIM_LAB_BIN="$<TARGET_FILE:vtim-lab>"
                                              VTIM_DRIVE_BIN="$<TARGET_FILE:vtim-drive>"
                                              VTIM_SERVER_BIN="$<TARGET_FILE:vtim-server>"
                                              VTIM_PROJECT_VERSION="${PROJECT_VERSION}"
                                              VTIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(cli_test vtim-import vtim-inspect vtim-lab vtim-drive vtim-server)
endif()
