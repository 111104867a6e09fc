# tests/fuzz/: libFuzzer targets for every decoder of outside data (docs/RELIABILITY.md,
# "Fuzzing"). Its own CMake project, because it needs clang (libFuzzer) while the main
# build uses gcc: tools/fuzz.sh configures it into build-fuzz/ with CC=clang
# CXX=clang++ and runs the targets. The project's own parts (mechanics/, db/, cache/,
# proto/, server/, tools/) are added from the repository, compiled with AddressSanitizer,
# UndefinedBehaviorSanitizer and libFuzzer's coverage; only what the targets link is built.
cmake_minimum_required(VERSION 3.22)
project(vtim_fuzz LANGUAGES C CXX)

if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "tests/fuzz needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}: use tools/fuzz.sh")
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

get_filename_component(VTIM_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)

# Every object, the project's and the targets', is instrumented. Undefined behaviour
# stops the run (no recovery), so libFuzzer records the input as a crash.
set(VTIM_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
add_compile_options(${VTIM_SANITIZE} -fsanitize=fuzzer-no-link)
add_link_options(${VTIM_SANITIZE})

# The project as a subdirectory: no tests, benchmarks or CUDA; nothing built unless a
# target needs it.
set(VTIM_BUILD_TESTS OFF CACHE BOOL "" FORCE)
set(VTIM_BUILD_BENCH OFF CACHE BOOL "" FORCE)
set(VTIM_CUDA OFF CACHE STRING "" FORCE)
add_subdirectory(${VTIM_ROOT} vtim EXCLUDE_FROM_ALL)

set(VTIM_FUZZ_TARGETS "" CACHE INTERNAL "")
function(vtim_fuzzer name)
  cmake_parse_arguments(F "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${F_SOURCES})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${VTIM_ROOT}/tests)
  target_link_libraries(${name} PRIVATE ${F_LIBS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
  set(VTIM_FUZZ_TARGETS ${VTIM_FUZZ_TARGETS} ${name} CACHE INTERNAL "")
endfunction()

# Tile blobs as the store holds them.
vtim_fuzzer(surface_tile_fuzzer SOURCES surface_tile_fuzzer.cc LIBS vtim_tile)
vtim_fuzzer(soil_tile_fuzzer SOURCES soil_tile_fuzzer.cc LIBS vtim_tile)
vtim_fuzzer(nurbs_patch_fuzzer SOURCES nurbs_patch_fuzzer.cc LIBS vtim_tile)
# The importers' file readers.
vtim_fuzzer(xyz_csv_fuzzer SOURCES xyz_csv_fuzzer.cc LIBS vtim_import_lib)
vtim_fuzzer(nurbs_json_fuzzer SOURCES nurbs_json_fuzzer.cc LIBS vtim_import_lib)
vtim_fuzzer(opencrg_fuzzer SOURCES opencrg_fuzzer.cc LIBS vtim_import_lib)
vtim_fuzzer(ascii_grid_fuzzer SOURCES ascii_grid_fuzzer.cc LIBS vtim_import_lib)
# Request messages into the server's handlers, on a real database.
vtim_fuzzer(server_request_fuzzer SOURCES server_request_fuzzer.cc
            LIBS vtim_server_lib vtim_import_lib vtim_db vtim_proto)
target_include_directories(server_request_fuzzer PRIVATE ${VTIM_ROOT}/server/src)

add_custom_target(fuzzers DEPENDS ${VTIM_FUZZ_TARGETS})

# Writes the binary seeds of corpus/ with the project's encoders (run by hand).
add_executable(make_seeds make_seeds.cc)
target_link_libraries(make_seeds PRIVATE vtim_tile vtim_proto)
set_target_properties(make_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin EXCLUDE_FROM_ALL ON)
