#!/usr/bin/env bash
# Builds vtim and runs the whole test suite (CPU tests always; GPU tests skip where
# no device is present; the PostgreSQL tests must run: VTIM_PG_REQUIRED).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
bash tools/build.sh
cd build
# The PostgreSQL tests start their own server (tests/support/pg_server.h): here, where
# install-deps.sh installed PostgreSQL, one that cannot start fails instead of skipping.
export VTIM_PG_REQUIRED=1
ctest -j2 --output-on-failure --timeout 600
