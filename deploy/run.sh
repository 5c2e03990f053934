#!/usr/bin/env bash
# The main job: set up, build, then run the pipeline with the CLI on a real textured sample
# asset: LODs at 50/25/10% by every method, each scored against the original, a score table,
# and every written glTF through the Khronos validator. Output goes to out/ (OUT=DIR overrides,
# ASSET=FILE picks another asset). The gRPC server (issue 7) will take over the middle part.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/build.sh
OUT=${OUT:-out}
ASSET=${ASSET:-tests/data/ogre/jaiqua.obj}
L=build/bin/lodsmith
mkdir -p "$OUT"
name=$(basename "$ASSET"); name=${name%.*}
echo "== lodsmith info $ASSET"
$L info "$ASSET"
echo "== lodsmith convert $ASSET -o $OUT/$name.glb"
$L convert "$ASSET" -o "$OUT/$name.glb"
table="$OUT/$name-scores.tsv"
printf "method\ttarget\ttriangles\tscore\tfile\n" > "$table"
for method in direct meshopt voxel; do
  extra=()
  [ "$method" = voxel ] && extra=(--voxel-grid 128 --close 1)
  echo "== lodsmith simplify $ASSET --method $method --ratio 0.5,0.25,0.1"
  $L simplify "$ASSET" -o "$OUT/$name-$method.glb" --method "$method" "${extra[@]}" --ratio 0.5,0.25,0.1 --json > "$OUT/$name-$method.json"
  python3 - "$OUT/$name-$method.json" "$method" "$L" "$ASSET" "$table" <<'PY'
import json, subprocess, sys
run, method, lodsmith, asset, table = sys.argv[1:]
for lod in json.load(open(run))["lods"]:
    score = subprocess.run([lodsmith, "score", asset, lod["file"], "--grid", "256"], capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1]
    with open(table, "a") as t:
        t.write(f"{method}\t{lod['target_triangles']}\t{lod['triangles']}\t{score}\t{lod['file']}\n")
PY
done
echo "== volumetric scores at 256^3 ($table)"
column -t -s $'\t' "$table" 2>/dev/null || cat "$table"
echo "== Khronos glTF validator"
node tests/validator/validate.js "$OUT"/*.glb | python3 -c '
import json, sys
reports = [json.loads(l) for l in sys.stdin if l.strip()]
errors = sum(r["errors"] for r in reports)
print(json.dumps({"files": len(reports), "errors": errors, "warnings": sum(r["warnings"] for r in reports)}))
sys.exit(1 if errors else 0)'
