#!/usr/bin/env bash
# Installs the Debian 12 packages vtim builds and runs with (as root; with sudo
# otherwise). Does nothing when they are all present. CUDA is optional and comes from
# /usr/local/cuda, not from apt. clang, libclang-rt-14-dev (libFuzzer and the
# sanitizers' runtimes) and llvm-14 (llvm-symbolizer) build and run tests/fuzz/.
# python3-venv and python3-setuptools install clients/python into a virtual environment
# (tests/python); python3-numpy gives its arrays. libcpp-httplib-dev serves vtim-inspect's
# web view; chromium (headless) tests the page.
# libpqxx-dev builds the PostgreSQL store; postgresql gives the tests initdb, pg_ctl
# and psql (they start their own server; the service Debian starts is not used).
set -euo pipefail
packages=(
  build-essential cmake ninja-build ccache pkg-config git
  libsqlite3-dev sqlite3 libeigen3-dev
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libssl-dev openssl
  libgtest-dev libgmock-dev libbenchmark-dev
  libgdal-dev gdal-bin nlohmann-json3-dev libpng-dev libcpp-httplib-dev libcli11-dev chromium
  python3 python3-grpcio python3-protobuf python3-venv python3-setuptools python3-numpy
  clang libclang-rt-14-dev llvm-14
  libpqxx-dev postgresql
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi
echo "vtim: installing ${missing[*]}"
sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
