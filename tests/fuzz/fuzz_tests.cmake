# The fuzz targets in the main build's ctest (included by tests/CMakeLists.txt): one
# entry builds them with clang through tools/fuzz.sh (a separate CMake configuration in
# build-fuzz/, configured once), then one entry per target runs it for
# VTIM_FUZZ_SECONDS over its committed seeds and regressions. Without clang and
# libFuzzer the build entry fails and says what to install (tools/install-deps.sh
# installs them).
set(VTIM_FUZZ_SECONDS 15 CACHE STRING "Seconds each fuzz target runs in ctest")
set(VTIM_FUZZ_TARGETS_CI surface_tile_fuzzer soil_tile_fuzzer nurbs_patch_fuzzer xyz_csv_fuzzer nurbs_json_fuzzer
    opencrg_fuzzer ascii_grid_fuzzer server_request_fuzzer)
add_test(NAME fuzz_build COMMAND bash ${PROJECT_SOURCE_DIR}/tools/fuzz.sh build)
set_tests_properties(fuzz_build PROPERTIES FIXTURES_SETUP vtim_fuzzers TIMEOUT 3600 RUN_SERIAL ON)
foreach(t ${VTIM_FUZZ_TARGETS_CI})
  add_test(NAME fuzz_${t} COMMAND bash ${PROJECT_SOURCE_DIR}/tools/fuzz.sh run ${t} ${VTIM_FUZZ_SECONDS})
  set_tests_properties(fuzz_${t} PROPERTIES FIXTURES_REQUIRED vtim_fuzzers TIMEOUT 300)
endforeach()
