#!/usr/bin/env bash
# On the GPU machine (CUDA and CMake only): builds the device-side parts, runs the
# CPU and GPU tests, compute-sanitizer memcheck and racecheck on a GPU test, and the
# GPU benchmark. Logs go to $OUT (or ./gpu-check-output). GoogleTest's sources come
# from .gtest-src (a copy of /usr/src/googletest made on the development machine).
set -uo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-$PWD/gpu-check-output}"
mkdir -p "$out"
build=/tmp/vtim-gpu-build
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$out/gpu.txt"
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVTIM_DEVICE_ONLY=ON -DVTIM_CUDA=ON \
  -DVTIM_GTEST_SOURCE_DIR="$PWD/.gtest-src" -DCMAKE_DISABLE_FIND_PACKAGE_GTest=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_benchmark=ON >"$out/configure.log" 2>&1 || { tail -30 "$out/configure.log"; exit 1; }
cmake --build "$build" -j"$(nproc)" >"$out/build.log" 2>&1 || { tail -40 "$out/build.log"; exit 1; }
echo "== CPU tests"
"$build/tests/mechanics_test" >"$out/mechanics_test.log" 2>&1; echo "mechanics_test rc=$?"; tail -3 "$out/mechanics_test.log"
"$build/tests/cache_test" >"$out/cache_test.log" 2>&1; echo "cache_test rc=$?"; tail -3 "$out/cache_test.log"
echo "== GPU tests"
"$build/tests/gpu_test" 2>&1 | tee "$out/gpu_test.log" | grep -E "device:|one step|60 steps|30 wheel steps|clustered r|OK|FAILED|PASSED|Failure"
echo "== compute-sanitizer"
compute-sanitizer --tool memcheck --error-exitcode 9 "$build/tests/gpu_test" --gtest_filter='*OneStep*' >"$out/memcheck.log" 2>&1
echo "memcheck rc=$?"; grep -E "ERROR SUMMARY|PASSED|FAILED" "$out/memcheck.log" | tail -3
compute-sanitizer --tool racecheck --error-exitcode 9 "$build/tests/gpu_test" --gtest_filter='*OneStep*' >"$out/racecheck.log" 2>&1
echo "racecheck rc=$?"; grep -E "RACECHECK SUMMARY|ERROR SUMMARY|PASSED|FAILED" "$out/racecheck.log" | tail -3
echo "== GPU benchmark"
"$build/bin/gpu_soil_bench" --repeat 5 2>&1 | tee "$out/gpu_soil_bench.log"
