#!/usr/bin/env bash
# The main job on the built-in demo: installs what is missing, builds, creates the
# demo terrain in a local SQLite file, starts vtim-server on loopback (CPU backend
# when no GPU), queries it with the Python example client, and stops the server.
# Everything it writes goes to demo-output/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/install-deps.sh
bash tools/build.sh
out="$PWD/demo-output"
mkdir -p "$out"
db="$out/vtim-demo.sqlite"
rm -f "$db" "$db-wal" "$db-shm"
build/bin/vtim-import demo --db "$db"
build/bin/vtim-server --db "$db" --listen 127.0.0.1:0 >"$out/server.log" 2>&1 &
server=$!
trap 'kill $server 2>/dev/null || true' EXIT
for _ in $(seq 100); do
  grep -q "listening on" "$out/server.log" && break
  kill -0 $server 2>/dev/null || { cat "$out/server.log"; exit 1; }
  sleep 0.1
done
address=$(sed -n 's/^listening on //p' "$out/server.log")
cat "$out/server.log"
/usr/bin/python3 tools/python/vtim_query_line.py --target "$address" --terrain demo \
  --from 5 150 --to 395 150 --points 40 | tee "$out/query-line.csv"
kill -TERM $server
wait $server
trap - EXIT
echo "vtim demo: database $db, server log $out/server.log, heights along y = 150 m in $out/query-line.csv"
