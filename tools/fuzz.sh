#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz/ with clang (AddressSanitizer and
# UndefinedBehaviorSanitizer) into build-fuzz/ and runs them, each for a fixed time
# over its committed seeds and regressions (docs/RELIABILITY.md, "Fuzzing").
#
#   bash tools/fuzz.sh                   build, then run every target for VTIM_FUZZ_SECONDS
#   bash tools/fuzz.sh build             configure (once) and build
#   bash tools/fuzz.sh run TARGET [S]    run one target for S seconds (default VTIM_FUZZ_SECONDS)
#   bash tools/fuzz.sh list              the targets' names
#
# Environment: VTIM_FUZZ_SECONDS (default 15), VTIM_JOBS (compile jobs, default 2),
# VTIM_FUZZ_ARGS (more libFuzzer flags, e.g. "-jobs=2 -workers=2"). New inputs a run
# finds go to build-fuzz/corpus/TARGET, crashes to build-fuzz/crashes/TARGET; the
# committed tests/fuzz/corpus/ is only read.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
out=$root/build-fuzz
targets=(surface_tile_fuzzer soil_tile_fuzzer nurbs_patch_fuzzer xyz_csv_fuzzer nurbs_json_fuzzer opencrg_fuzzer
         ascii_grid_fuzzer server_request_fuzzer)
seconds=${VTIM_FUZZ_SECONDS:-15}

need_clang() {
  local missing=""
  command -v clang >/dev/null 2>&1 || missing="clang"
  command -v clang++ >/dev/null 2>&1 || missing="$missing clang++"
  if [ -z "$missing" ] && ! ls "$(clang -print-resource-dir)"/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1; then
    missing="libclang_rt.fuzzer (package libclang-rt-14-dev)"
  fi
  if [ -n "$missing" ]; then
    echo "vtim fuzz: FAILED: the fuzz targets need clang with libFuzzer; missing: $missing." >&2
    echo "vtim fuzz: install them with: bash tools/install-deps.sh (apt: clang libclang-rt-14-dev llvm-14)" >&2
    exit 1
  fi
}

build() {
  need_clang
  if [ ! -f "$out/build.ninja" ]; then
    mkdir -p "$out"
    CC=clang CXX=clang++ cmake -S tests/fuzz -B "$out" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
      -DCMAKE_C_COMPILER_LAUNCHER=ccache -DCMAKE_CXX_COMPILER_LAUNCHER=ccache >"$out/configure.log" 2>&1 \
      || { cat "$out/configure.log"; rm -rf "$out"; exit 1; }
  fi
  cmake --build "$out" -j"${VTIM_JOBS:-2}" --target fuzzers
}

run() {
  local t=$1 s=${2:-$seconds}
  local bin=$out/bin/$t
  [ -x "$bin" ] || { echo "vtim fuzz: $bin is not built (bash tools/fuzz.sh build)" >&2; exit 1; }
  local seeds=$root/tests/fuzz/corpus/$t regressions=$root/tests/fuzz/regressions/$t
  local work=$out/corpus/$t crashes=$out/crashes/$t
  mkdir -p "$work" "$crashes"
  local dirs=("$work" "$seeds")
  [ -d "$regressions" ] && dirs+=("$regressions")
  local dict=()
  [ -f "$root/tests/fuzz/$t.dict" ] && dict=(-dict="$root/tests/fuzz/$t.dict")
  export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:symbolize=1}
  export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
  echo "vtim fuzz: $t for ${s} s over ${dirs[*]#$root/}"
  # shellcheck disable=SC2086
  # A fixed seed (VTIM_FUZZ_SEED, default 1): a bounded run in CI walks the same
  # mutations each time, so it fails only for a change, not by luck; longer runs by
  # hand should set another seed (or 0 for a random one).
  "$bin" -max_total_time="$s" -seed="${VTIM_FUZZ_SEED:-1}" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$crashes/" "${dict[@]}" ${VTIM_FUZZ_ARGS:-} "${dirs[@]}"
}

case "${1:-all}" in
  build) build ;;
  run) [ $# -ge 2 ] || { echo "usage: tools/fuzz.sh run TARGET [SECONDS]" >&2; exit 2; }; run "$2" "${3:-}" ;;
  list) printf '%s\n' "${targets[@]}" ;;
  all)
    build
    for t in "${targets[@]}"; do run "$t"; done
    ;;
  *) echo "usage: tools/fuzz.sh [build | run TARGET [SECONDS] | list]" >&2; exit 2 ;;
esac
