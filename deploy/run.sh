#!/usr/bin/env bash
# The main job: set up, build, start lodsmith-server on its embedded defaults (in-process worker
# pool, data in a temporary folder, a free loopback port), and submit a real textured sample asset
# with the CLI: a sweep (direct, voxel with open/close in {0,1}^2, meshopt; LODs at 50/25/10%; a
# 20-point score curve per setting) whose candidates stream back as they are scored; the best LOD
# per budget comes back Draco-compressed (a baked texture where a voxel LOD wins), with the whole
# chain in lods.glb and report.json / report.html; the score table is printed, every glTF goes
# through the Khronos validator, and the server is stopped (SIGTERM, graceful).
# Output: out/<asset>/ (OUT=DIR and ASSET=FILE override).
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/build.sh
OUT=${OUT:-out}
ASSET=${ASSET:-tests/data/ogre/jaiqua.obj}
L=build/bin/lodsmith
name=$(basename "$ASSET"); name=${name%.*}
DIR="$OUT/$name"
mkdir -p "$DIR"
echo "== lodsmith info $ASSET"
$L info "$ASSET"
DATA=$(mktemp -d /tmp/lodsmith-server.XXXXXX)
echo "== lodsmith-server --listen 127.0.0.1:0 --data $DATA"
build/bin/lodsmith-server --listen 127.0.0.1:0 --data "$DATA" --port-file "$DATA/port" > "$DATA/server.log" 2>&1 &
SERVER=$!
stop_server() { kill -TERM "$SERVER" 2>/dev/null && wait "$SERVER" || true; }
trap 'stop_server; rm -rf "$DATA"' EXIT
for _ in $(seq 100); do [ -s "$DATA/port" ] && break; sleep 0.1; done
[ -s "$DATA/port" ] || { cat "$DATA/server.log"; exit 1; }
SERVER_ADDR=127.0.0.1:$(head -1 "$DATA/port")
echo "== lodsmith submit $ASSET --server $SERVER_ADDR -o $DIR"
$L submit "$ASSET" --server "$SERVER_ADDR" -o "$DIR" --methods direct,voxel,meshopt --open 0,1 --close 0,1 --curve 20
stop_server
echo "== server log"
cat "$DATA/server.log"
echo "== score table: best score per setting at each LOD budget (256^3; * = selected)"
python3 - "$DIR/report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
budgets = sorted({c["lod"] for c in r["candidates"] if c["lod"] >= 0})
chosen = {(s["lod"], s["label"]) for s in r["selected"]}
print(f"{'setting':<20}" + "".join(f"{'LOD ' + str(b + 1):>12}" for b in budgets))
for s in r["settings"]:
    row = f"{s['label']:<20}"
    for b in budgets:
        sc = [c["score"] for c in r["candidates"] if c["label"] == s["label"] and c["lod"] == b]
        mark = "*" if (b, s["label"]) in chosen else " "
        row += f"{(f'{max(sc):.4f}' if sc else '-'):>11}{mark}"
    print(row)
print(f"{len(r['candidates'])} candidates in {r['seconds']:.1f} s; report: {sys.argv[1].replace('.json', '.html')}")
PY
echo "== Khronos glTF validator"
node tests/validator/validate.js "$DIR"/*.glb | python3 -c '
import json, sys
reports = [json.loads(l) for l in sys.stdin if l.strip()]
errors = sum(r["errors"] for r in reports)
print(json.dumps({"files": len(reports), "errors": errors, "warnings": sum(r["warnings"] for r in reports)}))
sys.exit(1 if errors else 0)'
