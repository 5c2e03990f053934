#!/usr/bin/env bash
# The main job: set up, build, then run the CLI on a real sample asset and print what it did.
# Output goes to out/ (override with OUT=DIR).
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/build.sh
OUT=${OUT:-out}
mkdir -p "$OUT"
ASSET=tests/data/ogre/penguin.obj
echo "== lodsmith info $ASSET"
build/bin/lodsmith info "$ASSET"
echo "== lodsmith convert $ASSET -o $OUT/penguin.glb"
build/bin/lodsmith convert "$ASSET" -o "$OUT/penguin.glb"
echo "== lodsmith info $OUT/penguin.glb"
build/bin/lodsmith info "$OUT/penguin.glb"
echo "== Khronos glTF validator"
node tests/validator/validate.js "$OUT/penguin.glb"
