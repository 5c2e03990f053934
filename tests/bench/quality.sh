#!/usr/bin/env bash
# Quality bar of issue 4: volumetric score at 256^3 of `direct` and `meshopt` at 50/25/10% on
# real assets, side by side; the winner is decided at equal triangle counts.
# Usage: tests/bench/quality.sh [build/bin/lodsmith] [out-dir]
set -euo pipefail
LODSMITH=${1:-build/bin/lodsmith}
OUT=${2:-$(mktemp -d)}
mkdir -p "$OUT"
M=/usr/share/assimp/models
ASSETS=("$M/OBJ/WusonOBJ.obj" "$M/OBJ/spider.obj" "$M/PLY/Wuson.ply" "$M/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb")
printf "%-22s %5s %9s %9s %9s %9s %8s %s\n" asset ratio tris_dir tris_mo direct meshopt winner note
for a in "${ASSETS[@]}"; do
  name=$(basename "$a"); name=${name%.*}
  for m in direct meshopt; do
    "$LODSMITH" simplify "$a" -o "$OUT/$name-$m.glb" --ratio 0.5,0.25,0.1 --method "$m" --json > "$OUT/$name-$m.json"
  done
  i=0
  for r in 0.5 0.25 0.1; do
    i=$((i + 1))
    td=$(python3 -c "import json;print(json.load(open('$OUT/$name-direct.json'))['lods'][$((i-1))]['triangles'])")
    tm=$(python3 -c "import json;print(json.load(open('$OUT/$name-meshopt.json'))['lods'][$((i-1))]['triangles'])")
    sd=$("$LODSMITH" score "$a" "$OUT/$name-direct-lod$i.glb" --grid 256 | tail -1)
    sm=$("$LODSMITH" score "$a" "$OUT/$name-meshopt-lod$i.glb" --grid 256 | tail -1)
    note=""
    # The bar compares equal triangle counts: where meshopt stops well above the target (seams
    # or locked borders it cannot cross), direct is also run to meshopt's count.
    if [ "$tm" -gt $((td + td / 50)) ]; then
      "$LODSMITH" simplify "$a" -o "$OUT/$name-direct-eq$i.glb" --triangles "$tm" --method direct > /dev/null
      se=$("$LODSMITH" score "$a" "$OUT/$name-direct-eq$i.glb" --grid 256 | tail -1)
      note="direct at $tm triangles: $se"
      sd_cmp=$se
    else
      sd_cmp=$sd
    fi
    w=$(python3 -c "print('direct' if $sd_cmp >= $sm else 'meshopt')")
    printf "%-22s %5s %9s %9s %9s %9s %8s %s\n" "$name" "$r" "$td" "$tm" "$sd" "$sm" "$w" "$note"
  done
done
