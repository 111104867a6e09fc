# bench/: Google Benchmark programs; their results go into docs/PERFORMANCE.md.
if(NOT VTIM_DEVICE_ONLY AND benchmark_FOUND)
  add_executable(query_bench query_bench.cc)
  target_include_directories(query_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(query_bench PRIVATE vtim_server_lib vtim_import_lib vtim_proto benchmark::benchmark)
  target_compile_definitions(query_bench PRIVATE VTIM_SHARED_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data")
  set_target_properties(query_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

  add_executable(store_bench store_bench.cc)
  target_include_directories(store_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(store_bench PRIVATE vtim_import_lib benchmark::benchmark)
  set_target_properties(store_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

  # Several shared servers on one PostgreSQL terrain (issue 17): throughput with 1, 2
  # and 3 servers and the cost of a tile changing hands.
  add_executable(multiserver_bench multiserver_bench.cc)
  target_include_directories(multiserver_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(multiserver_bench PRIVATE vtim_import_lib vtim_proto)
  set_target_properties(multiserver_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

  add_executable(step_bench step_bench.cc)
  target_include_directories(step_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(step_bench PRIVATE vtim_server_lib vtim_import_lib vtim_proto)
  set_target_properties(step_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

# The soak: a real server process under 16 simulators and query clients for minutes,
# its RSS over time, and every step number once (docs/RELIABILITY.md). Not a CI test.
if(NOT VTIM_DEVICE_ONLY)
  add_executable(soak_bench soak_bench.cc)
  target_include_directories(soak_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(soak_bench PRIVATE vtim_import_lib vtim_proto)
  target_compile_definitions(soak_bench PRIVATE VTIM_SERVER_BIN="$<TARGET_FILE:vtim-server>")
  add_dependencies(soak_bench vtim-server)
  set_target_properties(soak_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

# A client of the public API alone (gRPC, no engine), so it runs beside a server on
# another machine: steps over gRPC against any backend, and step-by-step traces.
if(NOT VTIM_DEVICE_ONLY)
  add_executable(grpc_step_bench grpc_step_bench.cc)
  target_link_libraries(grpc_step_bench PRIVATE vtim_proto)
  set_target_properties(grpc_step_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

if(benchmark_FOUND)
  add_executable(soil_bench soil_bench.cc)
  target_link_libraries(soil_bench PRIVATE vtim_mechanics benchmark::benchmark Threads::Threads)
  set_target_properties(soil_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endif()

# The GPU's benchmarks (built wherever nvcc is found; they say so and stop without a device).
if(VTIM_HAVE_CUDA)
  foreach(name gpu_soil_bench gpu_query_bench gpu_step_bench)
    add_executable(${name} ${name}.cc)
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
    target_link_libraries(${name} PRIVATE vtim_cuda vtim_engine)
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
  endforeach()
endif()

# Queries while a long step runs, on every backend this build has (also in the
# device-only build: CMake and nvcc alone).
add_executable(query_during_step_bench query_during_step_bench.cc)
target_include_directories(query_during_step_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(query_during_step_bench PRIVATE vtim_engine)
set_target_properties(query_during_step_bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
