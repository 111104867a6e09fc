#!/usr/bin/env bash
# On the GPU machine (CUDA and CMake only), most telling first: builds the GPU tests
# and benchmarks, runs the GPU tests and the paper's step through both engines; then,
# where .device-bundle/ came along (tools/device-bundle.sh), serves the demo with
# vtim-server --backend cuda and --backend cpu, drives the same steps on both and
# compares them, and times StepWheels over gRPC on loopback; then compute-sanitizer
# memcheck and racecheck on GPU tests, the other GPU benchmarks, the CPU tests, and an
# nsys summary of the step where nsys is installed.
# GoogleTest's sources come from .gtest-src (a copy of /usr/src/googletest made on
# the development machine). The logs are packed into $OUT/gpu-check-logs.tar.gz after
# every section (one file comes back; a run stopped at its limit brings back what it
# had logged).
# GPU_CHECK_QUICK=1: only the build, the GPU tests and the soil-step benchmark.
# GPU_CHECK_KERNELS=1: the build, the GPU tests, both step benchmarks and the
# sanitizers (no gRPC, no CPU tests, no profiles).
set -uo pipefail
cd "$(dirname "$0")/.."
out="${OUT:-$PWD/gpu-check-output}"
logs=/tmp/gpu-check-logs
mkdir -p "$out" "$logs"
pack() { tar -C /tmp -czf "$out/gpu-check-logs.tar.gz" gpu-check-logs; }
trap pack EXIT
build=/tmp/vtim-gpu-build
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$logs/gpu.txt"
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVTIM_DEVICE_ONLY=ON -DVTIM_CUDA=ON \
  -DVTIM_GTEST_SOURCE_DIR="$PWD/.gtest-src" -DCMAKE_DISABLE_FIND_PACKAGE_GTest=ON \
  -DCMAKE_DISABLE_FIND_PACKAGE_benchmark=ON >"$logs/configure.log" 2>&1 || { tail -30 "$logs/configure.log"; exit 1; }
# The GPU tests and benchmarks first; the CPU tests are built and run last.
cmake --build "$build" -j"$(nproc)" --target gpu_test gpu_step_bench gpu_soil_bench gpu_query_bench query_during_step_bench \
  >"$logs/build.log" 2>&1 || { tail -40 "$logs/build.log"; exit 1; }
echo "== GPU tests"
"$build/tests/gpu_test" >"$logs/gpu_test.log" 2>&1; echo "gpu_test rc=$?"
grep -E "device:|device cache:|1e5 points|one step|60 steps|30 wheel steps|resident soil|clustered r|side slip|tire contacts|tree walk r|clusters of each patch|^\[  (PASSED|FAILED|SKIPPED) |Failure" "$logs/gpu_test.log" | head -40
if [ "${GPU_CHECK_QUICK:-0}" = 1 ]; then
  "$build/bin/gpu_soil_bench" --repeat 5 2>&1 | tee "$logs/gpu_soil_bench.log"
  exit 0
fi
pack
echo "== the paper's step through the engines"
"$build/bin/gpu_step_bench" --steps 20 --cpu-steps 3 2>&1 | tee "$logs/gpu_step_bench.log"
pack
echo "== 1e5-point queries during a long step, both backends"
"$build/bin/query_during_step_bench" --backend all 2>&1 | tee "$logs/query_during_step.log"
pack
if [ "${GPU_CHECK_KERNELS:-0}" = 1 ]; then
  "$build/bin/gpu_soil_bench" --repeat 5 2>&1 | tee "$logs/gpu_soil_bench.log"
fi
if [ -d .device-bundle ] && [ "${GPU_CHECK_KERNELS:-0}" != 1 ]; then
  echo "== vtim-server over gRPC (bundle built on the development machine)"
  export LD_LIBRARY_PATH="$PWD/.device-bundle/lib"
  bin=.device-bundle/bin
  for backend in cuda cpu; do
    db=/tmp/demo-$backend.sqlite
    cp .device-bundle/demo.sqlite "$db"
    "$bin/vtim-server" --db "$db" --listen 127.0.0.1:0 --backend $backend >"$logs/server-$backend.log" 2>&1 &
    pid=$!
    for _ in $(seq 100); do grep -q "listening on" "$logs/server-$backend.log" && break; sleep 0.1; done
    head -5 "$logs/server-$backend.log"
    addr=$(sed -n 's/^listening on //p' "$logs/server-$backend.log")
    if [ -z "$addr" ]; then echo "server ($backend) did not start"; kill $pid 2>/dev/null; continue; fi
    "$bin/grpc_step_bench" --server "$addr" --trace "$logs/trace-$backend.csv" --steps 300 || echo "trace rc=$?"
    "$bin/grpc_step_bench" --server "$addr" --seconds 3 2>&1 | tee "$logs/grpc-$backend.txt"
    kill -TERM $pid; wait $pid
  done
  python3 .device-bundle/compare_traces.py "$logs/trace-cpu.csv" "$logs/trace-cuda.csv"
  echo "trace comparison rc=$?"
fi
pack
echo "== compute-sanitizer"
filter='*OneStep*:*ResidentSoil*:*SideSlip*:GpuTire.*:*ClusteredSums*:*WalkingTheClusterTreeSteps*:DeviceCacheTest.ARepeated*:DeviceCacheTest.ManyPatches*'
compute-sanitizer --tool memcheck --error-exitcode 9 "$build/tests/gpu_test" --gtest_filter="$filter" >"$logs/memcheck.log" 2>&1
echo "memcheck rc=$?"; grep -E "ERROR SUMMARY|PASSED|FAILED" "$logs/memcheck.log" | tail -3
compute-sanitizer --tool racecheck --error-exitcode 9 "$build/tests/gpu_test" --gtest_filter="$filter" >"$logs/racecheck.log" 2>&1
echo "racecheck rc=$?"; grep -E "RACECHECK SUMMARY|ERROR SUMMARY|PASSED|FAILED" "$logs/racecheck.log" | tail -3
# Where any hazards are: the pairs of accesses, most frequent first (also in
# $OUT/racecheck-hazards.txt, a small file of its own).
grep -E -A1 "Race reported|access at|hazard" "$logs/racecheck.log" | sed -E 's/0x[0-9a-f]+//g; s/^=+ *//' \
  | cut -c1-240 | sort | uniq -c | sort -rn | head -40 >"$out/racecheck-hazards.txt"
head -16 "$out/racecheck-hazards.txt"
pack
if [ "${GPU_CHECK_KERNELS:-0}" = 1 ]; then exit 0; fi
echo "== GPU benchmarks"
"$build/bin/gpu_query_bench" --repeat 20 2>&1 | tee "$logs/gpu_query_bench.log"
"$build/bin/gpu_soil_bench" --repeat 5 2>&1 | tee "$logs/gpu_soil_bench.log"
pack
if command -v ncu >/dev/null; then
  echo "== ncu: the stress kernel of the paper's wheel (r = 0.25, scan)"
  timeout 150 ncu --kernel-name regex:StressAndCompaction --launch-skip 1 --launch-count 1 --section SpeedOfLight \
    --section Occupancy --section LaunchStats --section WarpStateStats --section SchedulerStats \
    "$build/bin/gpu_soil_bench" --repeat 1 >"$logs/ncu.txt" 2>&1
  echo "ncu rc=$?"
  cp "$logs/ncu.txt" "$out/ncu.txt" 2>/dev/null
  grep -E "Duration|Registers Per|Achieved Occupancy|Theoretical Occupancy|Block Limit|Compute \(SM\) Throughput|Memory Throughput|Warp Cycles Per Issued|Issued Warp|No Eligible|Stall|One or More" "$logs/ncu.txt" | head -24
  pack
fi
echo "== CPU tests"
cmake --build "$build" -j"$(nproc)" >>"$logs/build.log" 2>&1 || { tail -40 "$logs/build.log"; exit 1; }
"$build/tests/mechanics_test" >"$logs/mechanics_test.log" 2>&1; echo "mechanics_test rc=$?"; tail -1 "$logs/mechanics_test.log"
"$build/tests/cache_test" >"$logs/cache_test.log" 2>&1; echo "cache_test rc=$?"; tail -1 "$logs/cache_test.log"
pack
if command -v nsys >/dev/null; then
  echo "== nsys: the paper's step, kernels and copies"
  timeout 180 nsys profile -o "$logs/step" -t cuda --force-overwrite true "$build/bin/gpu_step_bench" --steps 6 --cpu-steps 2 \
    >"$logs/nsys.log" 2>&1
  nsys stats -r cuda_gpu_kern_sum,cuda_gpu_mem_time_sum "$logs/step.nsys-rep" 2>&1 | cut -c1-180 | head -60 \
    | tee "$logs/nsys-stats.txt"
  rm -f "$logs/step.nsys-rep" "$logs/step.sqlite"
fi
