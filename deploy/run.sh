#!/usr/bin/env bash
# The main job: set up, build, then run the product with the CLI on a real textured sample asset:
# a sweep (direct, voxel with open/close in {0,1}^2, meshopt; LODs at 50/25/10%; a 20-point score
# curve per setting), every candidate scored against the original, the best LOD per budget written
# Draco-compressed with a baked texture where a voxel LOD wins, the whole chain in lods.glb, the
# score table printed (and in report.json / report.html), every glTF through the Khronos validator.
# Output: out/<asset>/ (OUT=DIR and ASSET=FILE override). The gRPC server (issue 7) will run the
# same sweep behind its API.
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
echo "== lodsmith sweep $ASSET -o $DIR"
$L sweep "$ASSET" -o "$DIR" --methods direct,voxel,meshopt --open 0,1 --close 0,1 --curve 20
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
