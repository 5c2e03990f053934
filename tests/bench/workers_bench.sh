#!/usr/bin/env bash
# Throughput of the Redis-fed pool with 1, 2 and 3 lodsmith-worker processes (one task at a time
# each) on the same batch of jobs, side by side with the embedded pool, in one run. Prints the
# wall time per configuration and the speed-up against one worker.
# Usage: tests/bench/workers_bench.sh [BUILD_DIR=build] [JOBS=8]
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${1:-build}/bin
JOBS=${2:-8}
ASSET=tests/data/ogre/jaiqua.obj
W=$(mktemp -d /tmp/lodsmith-workers-bench.XXXXXX)
trap 'kill $(jobs -p) 2>/dev/null; rm -rf "$W"' EXIT
free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1]); s.close()'; }

run_batch() {  # run_batch NAME SERVER_ADDR
  local start end
  start=$(date +%s.%N)
  local ids=()
  for i in $(seq "$JOBS"); do
    ids+=("$($B/lodsmith submit "$ASSET" --server "$2" --detach --methods voxel --voxel-grid $((128 + 8 * i)) --texture none \
             --open 0,1,2 --close 0,1,2 --score-grid 128 --curve 5 2>/dev/null)")
  done
  for id in "${ids[@]}"; do $B/lodsmith watch "$id" --server "$2" > /dev/null; done
  end=$(date +%s.%N)
  python3 -c "print(f'{\"$1\":<22} {$end - $start:8.2f} s')"
  echo "$1 $(python3 -c "print($end - $start)")" >> "$W/times"
}

start_server() {  # start_server DIR [flags...] -> sets ADDR
  local dir=$1; shift
  $B/lodsmith-server --listen 127.0.0.1:0 --data "$dir" --port-file "$dir.port" --max-jobs-per-client 1000 "$@" > "$dir.log" 2>&1 &
  for _ in $(seq 100); do [ -s "$dir.port" ] && break; sleep 0.1; done
  ADDR=127.0.0.1:$(head -1 "$dir.port")
}

echo "batch: $JOBS jobs x 9 voxel settings on $ASSET; machine: $(nproc) cores"
start_server "$W/embedded"
run_batch "embedded pool ($(nproc) threads)" "$ADDR"
kill %1; wait %1 2>/dev/null || true

RP=$(free_port)
redis-server --port "$RP" --bind 127.0.0.1 --save "" --appendonly no > "$W/redis.log" 2>&1 &
sleep 0.5
for n in 1 2 3; do
  start_server "$W/redis-$n" --queue "redis://127.0.0.1:$RP"
  SERVER_PID=$!
  pids=()
  for w in $(seq "$n"); do
    $B/lodsmith-worker --queue "redis://127.0.0.1:$RP" --server "$ADDR" --cache "$W/cache-$n-$w" > "$W/w-$n-$w.log" 2>&1 &
    pids+=($!)
  done
  sleep 0.5
  run_batch "$n worker(s)" "$ADDR"
  kill "${pids[@]}" "$SERVER_PID"; wait "${pids[@]}" "$SERVER_PID" 2>/dev/null || true
done
python3 - "$W/times" <<'PY'
import sys
t = {}
for line in open(sys.argv[1]):
    name, s = line.rsplit(" ", 1)
    t[name] = float(s)
one = t["1 worker(s)"]
print("speed-up vs 1 worker: " + ", ".join(f"{n}: {one / t[n + ' worker(s)']:.2f}x" for n in ("1", "2", "3")))
emb = [k for k in t if k.startswith("embedded")][0]
print(f"3 workers vs embedded pool: {t[emb] / t['3 worker(s)']:.2f}x")
PY
