#!/usr/bin/env bash
# Runs every libFuzzer harness for SECONDS each (default 60) under ASan+UBSan, seeded from the
# Debian assimp test models and the project's own files. A crash fails the run and leaves its
# input in OUT/<harness>/ (default: a temp dir, printed); copy it to tests/fuzz/regressions/<format>/
# so CTest replays it forever. Longer runs: tests/fuzz/run.sh BUILD_DIR 3600.
# Usage: tests/fuzz/run.sh [BUILD_DIR=build-asan] [SECONDS=60] [OUT]; LODSMITH_FUZZ_ONLY="glb ply" picks harnesses,
# LODSMITH_FUZZ_JOBS how many run at once (default: one per core).
set -uo pipefail
cd "$(dirname "$0")/../.."
BUILD=${1:-build-asan}
SECONDS_EACH=${2:-60}
OUT=${3:-$(mktemp -d)}
M=/usr/share/assimp/models
echo "fuzz: $SECONDS_EACH s per harness, work in $OUT"
seed() {  # seed DIR PATTERN...
  local dir=$1; shift
  mkdir -p "$dir"
  for pattern in "$@"; do
    find $M tests/data -iname "$pattern" -size -2M -print0 2>/dev/null | xargs -0 -r -I{} sh -c 'cp "$1" "$2/$(echo "$1" | md5sum | cut -c1-12)-$(basename "$1")"' _ {} "$dir"
  done
  cp tests/fuzz/regressions/"$(basename "$dir")"/* "$dir"/ 2>/dev/null || true
  cp tests/fuzz/seeds/"$(basename "$dir")"/* "$dir"/ 2>/dev/null || true  # our own Draco files
}
# One harness: seeds its corpus, fuzzes, and leaves its one-line result in $OUT/<harness>.result.
fuzz_one() {
  local format=$1 bin="$BUILD/bin/fuzz_$1" corpus="$OUT/corpus/$1"
  case $format in
    gltf) seed "$corpus" '*.gltf' ;;
    glb) seed "$corpus" '*.glb' ;;
    obj) seed "$corpus" '*.obj'
         # OBJ + MTL seeds: the OBJ, a "#MTL" line, then its material library.
         for o in $M/OBJ/spider.obj $M/OBJ/box.obj tests/data/ogre/penguin.obj; do
           m=$(awk '$1=="mtllib"{print $2; exit}' "$o"); [ -n "$m" ] && [ -f "$(dirname "$o")/$m" ] || continue
           { sed "s/^mtllib .*/mtllib m.mtl/" "$o"; printf '\n#MTL\n'; cat "$(dirname "$o")/$m"; } > "$corpus/with-mtl-$(basename "$o")"
         done ;;
    ply) seed "$corpus" '*.ply' ;;
    stl) seed "$corpus" '*.stl' ;;
    draco) seed "$corpus" '*.drc' ;;
    image) seed "$corpus" '*.png' '*.jpg' '*.jpeg' '*.bmp' '*.tga' ;;
    request|pipeline) mkdir -p "$corpus"; cp tests/fuzz/seeds/"$format"/* "$corpus"/ 2>/dev/null || true
             cp tests/fuzz/regressions/"$format"/* "$corpus"/ 2>/dev/null || true ;;
  esac
  [ -n "$(ls -A "$corpus")" ] || printf 'seed' > "$corpus/empty-seed"
  local dict=()
  [ "$format" = gltf ] || [ "$format" = glb ] && dict=(-dict=tests/fuzz/gltf.dict)
  mkdir -p "$OUT/$format"
  if ASAN_OPTIONS=detect_leaks=0:allocator_may_return_null=1 "$bin" "${dict[@]}" -max_total_time="$SECONDS_EACH" \
       -rss_limit_mb=2048 -malloc_limit_mb=1024 -timeout=10 -print_final_stats=1 -artifact_prefix="$OUT/$format/" "$corpus" > "$OUT/$format.log" 2>&1; then
    echo "fuzz_$format: ok ($(grep -o 'stat::number_of_executed_units: [0-9]*' "$OUT/$format.log" | awk '{print $2}') runs)" > "$OUT/$format.result"
  else
    { echo "fuzz_$format: FAILED"; grep -E "ERROR|SUMMARY|Test unit written" "$OUT/$format.log" | head -5; } > "$OUT/$format.result"
  fi
}
# The harnesses run side by side, one per core (LODSMITH_FUZZ_JOBS): each is single-threaded, so
# a 2-core machine fuzzes two at a time for the same time per harness.
FORMATS=${LODSMITH_FUZZ_ONLY:-gltf glb obj ply stl draco image request pipeline}
for format in $FORMATS; do
  [ -x "$BUILD/bin/fuzz_$format" ] || { echo "fuzz: $BUILD/bin/fuzz_$format missing (configure with CXX=clang++ -DLODSMITH_FUZZ=ON)"; exit 1; }
done
JOBS=${LODSMITH_FUZZ_JOBS:-$(nproc)}
running=0
for format in $FORMATS; do
  if [ "$running" -ge "$JOBS" ]; then wait -n; running=$((running - 1)); fi
  fuzz_one "$format" &
  running=$((running + 1))
done
wait
status=0
for format in $FORMATS; do
  cat "$OUT/$format.result" 2>/dev/null || { echo "fuzz_$format: no result"; status=1; continue; }
  grep -q ": ok (" "$OUT/$format.result" || status=1
done
exit $status
