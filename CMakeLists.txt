# vtim: a deformable-terrain server for off-road vehicle simulators.
#
# Two shapes of build:
#   full (default)        everything: store (SQLite), import (GDAL), gRPC server, tools.
#   VTIM_DEVICE_ONLY=ON   only what runs on a GPU machine that has CUDA and CMake alone:
#                         mechanics/, cache/, their tests and benchmarks. No SQLite, gRPC
#                         or GDAL is looked for. GoogleTest comes from VTIM_GTEST_SOURCE_DIR
#                         (a copy of /usr/src/googletest) when it is not installed.
cmake_minimum_required(VERSION 3.22)
project(vtim VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

set(VTIM_CUDA AUTO CACHE STRING "Build the CUDA backend: AUTO (when nvcc is found), ON, OFF")
set_property(CACHE VTIM_CUDA PROPERTY STRINGS AUTO ON OFF)
option(VTIM_DEVICE_ONLY "Build only mechanics/ and cache/ (with tests and benchmarks)" OFF)
option(VTIM_BUILD_TESTS "Build the tests" ON)
option(VTIM_BUILD_BENCH "Build the benchmarks" ON)
set(VTIM_GTEST_SOURCE_DIR "" CACHE PATH "GoogleTest sources to build when no installed GTest is found")

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# --- CUDA ------------------------------------------------------------------------
set(VTIM_HAVE_CUDA OFF)
if(NOT VTIM_CUDA STREQUAL "OFF")
  if(NOT CMAKE_CUDA_COMPILER AND EXISTS /usr/local/cuda/bin/nvcc)
    set(CMAKE_CUDA_COMPILER /usr/local/cuda/bin/nvcc)
  endif()
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    set(CMAKE_CUDA_ARCHITECTURES 90)
    enable_language(CUDA)
    # CMake 3.25 does not know nvcc 13's C++20 flag; device code is C++17-clean.
    set(CMAKE_CUDA_STANDARD 17)
    set(CMAKE_CUDA_STANDARD_REQUIRED ON)
    find_package(CUDAToolkit REQUIRED)
    set(VTIM_HAVE_CUDA ON)
  elseif(VTIM_CUDA STREQUAL "ON")
    message(FATAL_ERROR "VTIM_CUDA=ON but no CUDA compiler (nvcc) was found")
  endif()
endif()
message(STATUS "vtim: CUDA backend ${VTIM_HAVE_CUDA} (VTIM_CUDA=${VTIM_CUDA}), device-only build ${VTIM_DEVICE_ONLY}")

add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-Wall> $<$<COMPILE_LANGUAGE:CXX>:-Wextra>)
# Host floats rounded one operation at a time (no contraction into FMA), as the
# device side does where both must agree (vtim/base/hostdev.h, MulRn and AddRn).
add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-ffp-contract=off>)

# --- Dependencies ---------------------------------------------------------------
find_package(Threads REQUIRED)
if(NOT VTIM_DEVICE_ONLY)
  find_package(SQLite3 REQUIRED)
  find_package(Protobuf REQUIRED)
  find_package(gRPC CONFIG REQUIRED)
  find_package(OpenSSL REQUIRED)  # libcrypto: token digests and checks of the TLS files
  find_package(GDAL REQUIRED)
  find_package(nlohmann_json REQUIRED)
  find_package(CLI11 CONFIG REQUIRED)  # libcli11-dev: the command line of every program (tools/cli/)
  find_package(PNG REQUIRED)
  find_program(VTIM_PROTOC protoc REQUIRED)
  find_program(VTIM_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
  find_program(VTIM_GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED)
  find_program(VTIM_DEBIAN_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
endif()

if(VTIM_BUILD_TESTS)
  enable_testing()
  find_package(GTest QUIET)
  if(NOT GTest_FOUND)
    if(VTIM_GTEST_SOURCE_DIR AND EXISTS "${VTIM_GTEST_SOURCE_DIR}/CMakeLists.txt")
      set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
      add_subdirectory("${VTIM_GTEST_SOURCE_DIR}" "${CMAKE_BINARY_DIR}/googletest" EXCLUDE_FROM_ALL)
      if(NOT TARGET GTest::gtest_main)  # GoogleTest >= 1.11 defines these itself
        add_library(GTest::gtest ALIAS gtest)
        add_library(GTest::gtest_main ALIAS gtest_main)
      endif()
    else()
      message(FATAL_ERROR "GoogleTest not found: install libgtest-dev or set VTIM_GTEST_SOURCE_DIR")
    endif()
  endif()
  include(GoogleTest)
endif()
if(VTIM_BUILD_BENCH)
  find_package(benchmark QUIET)
  if(NOT benchmark_FOUND)
    message(STATUS "vtim: Google Benchmark not found; only the benchmarks that need none are built")
  endif()
endif()

# --- Parts (dependencies point down) ----------------------------------------------
add_subdirectory(mechanics)
add_subdirectory(cache)
if(NOT VTIM_DEVICE_ONLY)
  add_subdirectory(proto)
  add_subdirectory(db)
  add_subdirectory(server)
  add_subdirectory(clients/cpp)
  add_subdirectory(tools)
endif()
if(VTIM_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(VTIM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
