#!/usr/bin/env bash
# Builds vtim and runs the whole test suite (CPU tests always; GPU tests skip where
# no device is present).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
bash tools/build.sh
cd build
ctest -j2 --output-on-failure --timeout 600
