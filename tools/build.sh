#!/usr/bin/env bash
# Configures and builds vtim into build/ with both cores (the tests too).
# VTIM_CUDA=AUTO: the CUDA parts are compiled where nvcc is found.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVTIM_CUDA="${VTIM_CUDA:-AUTO}" >build-configure.log 2>&1 \
  || { cat build-configure.log; exit 1; }
cmake --build build -j"${VTIM_JOBS:-2}"
