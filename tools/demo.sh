#!/usr/bin/env bash
# The main job on the built-in demo: installs what is missing, builds, creates the
# demo terrain in a local SQLite file, starts vtim-server on loopback (the CUDA
# backend where a GPU is found, else the CPU), drives the 8x8 preset across the
# terrain twice in the same track (forward, then back) and once crossing it, stops
# the server, and writes the maps and a profile of the ruts with vtim-inspect.
# Everything it writes goes to demo-output/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
bash tools/build.sh
out="$PWD/demo-output"
rm -rf "$out"
mkdir -p "$out"
db="$out/vtim-demo.sqlite"
build/bin/vtim-import demo --db "$db"
start_server() {
  build/bin/vtim-server --db "$db" --listen 127.0.0.1:0 >"$out/server.log" 2>&1 &
  server=$!
  for _ in $(seq 100); do
    grep -q "listening on" "$out/server.log" && break
    kill -0 $server 2>/dev/null || { cat "$out/server.log"; exit 1; }
    sleep 0.1
  done
  address=$(sed -n 's/^listening on //p' "$out/server.log")
}
start_server
trap 'kill $server 2>/dev/null || true' EXIT
# The demo's soil grid is 10 cm x 12 layers of 5 cm. Without a GPU the server runs the
# CPU backend, and a grid of 20 cm x 6 layers of 10 cm keeps the 8x8 at about real
# time on two cores (tested on the development machine: 199 steps/s of 5 ms).
if grep -q "with the cuda backend" "$out/server.log"; then
  echo "vtim demo: the server runs the CUDA backend, on the demo's soil grid (10 cm x 12 layers)"
else
  kill -TERM $server
  wait $server || true
  build/bin/vtim-import soil-grid --db "$db" --terrain demo --spacing 0.2 --layers 6x0.1
  start_server
  echo "vtim demo: no usable GPU, so the server runs the CPU backend, on a soil grid of 20 cm x 6 layers of" \
       "10 cm that keeps the drive at about real time here (it prints its real-time factor)"
fi
cat "$out/server.log"
# The Python client (clients/python, the vtim package) in a virtual environment in
# build/, with Debian's gRPC and protobuf (no network), built from a copy so that the
# source folder stays clean.
venv=build/demo-python
rm -rf build/demo-python-src
cp -r clients/python build/demo-python-src
[ -x "$venv/bin/python" ] || /usr/bin/python3 -m venv --system-site-packages "$venv"
VTIM_PROTO_DIR="$PWD/proto" "$venv/bin/python" -m pip install --no-index --no-build-isolation --quiet \
  build/demo-python-src >"$out/python-install.log" 2>&1 || { cat "$out/python-install.log"; exit 1; }
"$venv/bin/python" tools/python/vtim_query_line.py --target "$address" --terrain demo \
  --from 5 150 --to 395 150 --points 40 >"$out/query-line.csv"

# The drive: the 8x8 on a coarser tire (12 rings x 72 elements, its stiffness scaled
# to keep its load curve) at dt = 5 ms, on either backend.
drive=(build/bin/vtim-drive --server "$address" --terrain demo --vehicle 8x8 --tire-grid 12x72 --dt 0.005)
"${drive[@]}" --start 144,160,0 --path line:24 --repeat 2 --csv "$out/drive-track.csv" | tee "$out/drive-track.txt"
"${drive[@]}" --start 156,155,90 --path line:16 --csv "$out/drive-cross.csv" | tee "$out/drive-cross.txt"
kill -TERM $server  # the server writes its last checkpoint before it exits
wait $server
trap - EXIT

# What the driving did to the soil, from the database alone.
inspect=build/bin/vtim-inspect
"$inspect" summary --db "$db" --terrain demo | tee "$out/summary.txt"
box=140,150,172,172
"$inspect" map --db "$db" --terrain demo --layer dz --bbox $box --px 0.05 --out "$out/dz.png"
"$inspect" map --db "$db" --terrain demo --layer berm --bbox $box --px 0.05 --out "$out/berm.png"
"$inspect" map --db "$db" --terrain demo --layer density --depth 0.1 --bbox $box --px 0.05 --out "$out/density-0.1m.png"
"$inspect" map --db "$db" --terrain demo --layer energy --bbox $box --px 0.05 --out "$out/energy.png"
"$inspect" map --db "$db" --terrain demo --layer relief --z-factor 20 --bbox $box --px 0.05 --out "$out/relief.png"
"$inspect" profile --db "$db" --terrain demo --from 150,156 --to 150,164 --step 0.02 --out "$out/profile-track"
"$inspect" export --db "$db" --terrain demo --layer dz --format geotiff --bbox $box --px 0.05 --out "$out/dz.tif"
"$inspect" export --db "$db" --terrain demo --format vtk --bbox $box --out "$out/soil.vti"
echo
echo "vtim demo: everything is in $out:"
echo "  database              $db (open it with vtim-inspect or sqlite3)"
echo "  server log            $out/server.log"
echo "  heights along y=150   $out/query-line.csv (the Python example client)"
echo "  drives                $out/drive-track.csv, $out/drive-cross.csv (and their summaries, .txt)"
echo "  summary               $out/summary.txt"
echo "  maps (PNG)            $out/dz.png, berm.png, density-0.1m.png, energy.png, relief.png"
echo "  profile across track  $out/profile-track.png and .csv"
echo "  for QGIS / ParaView   $out/dz.tif (GeoTIFF), $out/soil.vti (VTK image data)"
