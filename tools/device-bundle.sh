#!/usr/bin/env bash
# On the development machine: packs what the GPU machine needs to serve over gRPC,
# which its image cannot build (no gRPC, SQLite or GDAL there), into .device-bundle/
# (ignored; name it in the device run's `carry`): vtim-server built here with CUDA,
# the gRPC client benchmark, the shared libraries they need beyond the C and C++
# runtimes and the CUDA driver (the GPU machine's own are newer), and a demo database.
# tools/gpu-check.sh uses it when it is there.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -x build/bin/vtim-server ] && [ -x build/bin/grpc_step_bench ] || { echo "build first (tools/build.sh)"; exit 1; }
out=.device-bundle
rm -rf "$out"
mkdir -p "$out/bin" "$out/lib"
for b in vtim-server grpc_step_bench; do
  strip -o "$out/bin/$b" "build/bin/$b"
  ldd "build/bin/$b" | awk '$3 ~ /^\// {print $3}' | while read -r lib; do
    case "$(basename "$lib")" in
      libc.so*|libm.so*|libstdc++.so*|libgcc_s.so*|ld-linux*|libpthread.so*|libdl.so*|librt.so*|libcuda.so*) ;;
      *) cp -nL "$lib" "$out/lib/" ;;
    esac
  done
done
build/bin/vtim-import demo --db "$out/demo.sqlite" >/dev/null
cp bench/compare_traces.py "$out/"
du -sh "$out"
