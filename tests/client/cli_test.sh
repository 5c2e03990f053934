#!/usr/bin/env bash
# The lodsmith CLI as a user runs it: real assets convert and validate (Khronos gltf-validator,
# 0 errors), keep every triangle and shrink; bad inputs exit 1 within a second with a message
# naming the file; usage errors exit 2.
# Usage: cli_test.sh LODSMITH VALIDATE_JS ASSIMP_MODELS TEST_DATA
set -u
LODSMITH=$1 VALIDATE=$2 M=$3 DATA=$4
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
pass=0 fail=0
ok() { pass=$((pass + 1)); }
bad() { fail=$((fail + 1)); echo "FAIL: $*"; }

triangles() { "$LODSMITH" info --json "$1" | python3 -c 'import json,sys; print(json.load(sys.stdin)["triangles"])'; }
# glb_check FILE PYTHON: runs the assertions in PYTHON with `j` = the GLB's JSON chunk.
glb_check() {
  python3 -c 'import json, struct, sys
d = open(sys.argv[1], "rb").read()
j = json.loads(d[20:20 + struct.unpack("<I", d[12:16])[0]])
exec(sys.argv[2])' "$1" "$2"
}

# Real assets: convert, validate, same triangle count; the two named in the issue also shrink.
for f in glTF2/BoxTextured-glTF/BoxTextured.gltf glTF2/BoxTextured-glTF-Binary/BoxTextured.glb \
         glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf glTF2/BoxTextured-glTF-pbrSpecularGlossiness/BoxTextured.gltf \
         glTF2/BoxTextured-glTF-techniqueWebGL/BoxTextured.gltf glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb \
         glTF2/BoxTexcoords-glTF/boxTexcoords.gltf OBJ/spider.obj OBJ/WusonOBJ.obj; do
  name=$(echo "$f" | tr '/' '_').glb
  if "$LODSMITH" convert "$M/$f" -o "$OUT/$name" > /dev/null 2>&1; then ok; else bad "convert $f"; continue; fi
  [ "$(triangles "$M/$f")" = "$(triangles "$OUT/$name")" ] && ok || bad "triangle count changed for $f"
  "$LODSMITH" convert "$M/$f" -o "$OUT/plain_$name" --no-draco > /dev/null 2>&1 && ok || bad "convert --no-draco $f"
done
for f in ogre/penguin.obj ogre/fish.obj ogre/jaiqua.obj; do
  "$LODSMITH" convert "$DATA/$f" -o "$OUT/$(basename $f).glb" --draco-position-bits 12 --draco-level 10 > /dev/null 2>&1 && ok || bad "convert $f"
done
for f in glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb glTF2/BoxTextured-glTF-Binary/BoxTextured.glb; do
  name=$(echo "$f" | tr '/' '_').glb
  [ "$(stat -c %s "$OUT/$name")" -lt "$(stat -c %s "$M/$f")" ] && ok || bad "$f did not shrink"
done
if node "$VALIDATE" "$OUT"/*.glb > "$OUT/validation.txt"; then ok; else bad "validator:"; grep -v '"errors":0' "$OUT/validation.txt"; fi
# BoxTexcoords' metallic-roughness map reads TEXCOORD_1: both sets and the texCoord are kept.
for name in glTF2_BoxTexcoords-glTF_boxTexcoords.gltf.glb plain_glTF2_BoxTexcoords-glTF_boxTexcoords.gltf.glb; do
  glb_check "$OUT/$name" 'p = j["meshes"][0]["primitives"][0]; assert {"TEXCOORD_0", "TEXCOORD_1"} <= set(p["attributes"]), p
assert j["materials"][0]["pbrMetallicRoughness"]["metallicRoughnessTexture"]["texCoord"] == 1' && ok || bad "TEXCOORD_1 lost in $name"
  "$LODSMITH" info --json "$OUT/$name" | python3 -c 'import json,sys; m = json.load(sys.stdin)["materials"][0]["maps"]
assert m == [{"map": "metallic-roughness", "texture": 0, "uv_set": 1}], m' && ok || bad "info does not show $name's map on uv1"
done
# A WebP texture (EXT_texture_webp, required; a data URI): read, and written back as PNG.
python3 -c 'import base64, json, struct, sys
buf = struct.pack("<15f", 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 1)
webp = "UklGRhoAAABXRUJQVlA4TA0AAAAvAAAAEAcQERGIiP4HAA=="
json.dump({"asset": {"version": "2.0"}, "extensionsUsed": ["EXT_texture_webp"], "extensionsRequired": ["EXT_texture_webp"],
  "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "material": 0}]}],
  "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}],
  "textures": [{"extensions": {"EXT_texture_webp": {"source": 0}}}],
  "images": [{"uri": "data:image/webp;base64," + webp, "mimeType": "image/webp"}],
  "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
                {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"}],
  "bufferViews": [{"buffer": 0, "byteLength": 36}, {"buffer": 0, "byteOffset": 36, "byteLength": 24}],
  "buffers": [{"byteLength": 60, "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}]},
  open(sys.argv[1], "w"))' "$OUT/webp.gltf"
"$LODSMITH" convert "$OUT/webp.gltf" -o "$OUT/webp.glb" > /dev/null 2>&1 && ok || bad "convert of a WebP-textured glTF"
glb_check "$OUT/webp.glb" 'assert j["images"][0]["mimeType"] == "image/png", j["images"]
assert "EXT_texture_webp" not in json.dumps(j)' && ok || bad "WebP texture not written back as PNG"
node "$VALIDATE" "$OUT/webp.glb" > /dev/null && ok || bad "the WebP asset's GLB does not validate"
# A gltfpack file (Debian's gltfpack: EXT_meshopt_compression over KHR_mesh_quantization, both
# required): simplified and scored like its original, the LODs valid.
if gltfpack -i "$M/OBJ/WusonOBJ.obj" -o "$OUT/wuson_packed.glb" -cc > /dev/null 2>&1; then ok; else bad "gltfpack (deploy/setup.sh installs it)"; fi
glb_check "$OUT/wuson_packed.glb" 'assert "EXT_meshopt_compression" in j["extensionsRequired"], j.get("extensionsRequired")' && ok || bad "gltfpack wrote no EXT_meshopt_compression"
[ "$(triangles "$OUT/wuson_packed.glb")" = "$(triangles "$M/OBJ/WusonOBJ.obj")" ] && ok || bad "the packed Wuson's triangle count differs"
"$LODSMITH" simplify "$OUT/wuson_packed.glb" -o "$OUT/wuson_packed_lod.glb" --ratio 0.5,0.1 > /dev/null 2>&1 && ok || bad "simplify of a gltfpack file"
node "$VALIDATE" "$OUT"/wuson_packed_lod-lod*.glb > /dev/null && ok || bad "the gltfpack file's LODs do not validate"
s=$("$LODSMITH" score "$M/OBJ/WusonOBJ.obj" "$OUT/wuson_packed.glb" --grid 128 | tail -1)
python3 -c "import sys; sys.exit(0 if float('$s') > 0.99 else 1)" && ok || bad "the packed Wuson scores $s against its original"

# Formats read through assimp (in the lodsmith-assimp process): an FBX with its textures beside
# it (embedded into the LODs), a COLLADA duck with a TGA, an OFF; every LOD valid. A sweep of a
# 12-triangle box at 10% (meshoptimizer used to return an empty LOD there, and the sweep failed).
mkdir -p "$OUT/fbx" && cp "$M/FBX/spider.fbx" "$M"/OBJ/*.jpg "$OUT/fbx/"
"$LODSMITH" simplify "$OUT/fbx/spider.fbx" -o "$OUT/fbx_spider.glb" --ratio 0.5,0.1 > /dev/null 2>&1 && ok || bad "simplify of an FBX"
glb_check "$OUT/fbx_spider-lod1.glb" 'assert len(j["images"]) >= 3, j.get("images")' && ok || bad "the FBX's textures are not in its LOD"
"$LODSMITH" convert "$OUT/fbx/spider.fbx" -o "$OUT/fbx_spider.glb" > /dev/null 2>&1 && ok || bad "convert of an FBX"
glb_check "$OUT/fbx_spider.glb" 'assert len(j["images"]) == 4, j.get("images")' && ok || bad "the FBX's four textures are not in its GLB"
"$LODSMITH" simplify "$M/Collada/duck.dae" -o "$OUT/dae_duck.glb" --ratio 0.25 > /dev/null 2>&1 && ok || bad "simplify of a COLLADA file"
glb_check "$OUT/dae_duck.glb" 'assert len(j["images"]) == 1, j.get("images")' && ok || bad "the duck's texture is not in its LOD"
"$LODSMITH" convert "$M/OFF/Wuson.off" -o "$OUT/off_wuson.glb" > /dev/null 2>&1 && ok || bad "convert of an OFF"
[ "$(triangles "$OUT/off_wuson.glb")" = "3732" ] && ok || bad "the OFF Wuson's triangle count"
# 3ds Max PBR materials through assimp: an emission of pi in emissiveFactor and a roughness of
# -2.2 come out in range (KHR_materials_emissive_strength carries the emission), named.
"$LODSMITH" convert "$M/FBX/maxPbrMaterial_specGloss.fbx" -o "$OUT/fbx_max.glb" > /dev/null 2> "$OUT/fbx_max.err" && grep -q "out of glTF's range: roughnessFactor -2.2 -> 0" "$OUT/fbx_max.err" && ok || bad "maxPbrMaterial: $(cat "$OUT/fbx_max.err")"
glb_check "$OUT/fbx_max.glb" 'assert abs(j["materials"][0]["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] - 3.14159) < 1e-4, j["materials"]' && ok || bad "maxPbrMaterial's emission"
node "$VALIDATE" "$OUT"/fbx_spider*.glb "$OUT/dae_duck.glb" "$OUT/off_wuson.glb" "$OUT/fbx_max.glb" > /dev/null && ok || bad "the assimp formats' GLBs do not validate"
"$LODSMITH" info "$M/X/anim_test.x" > "$OUT/crash.txt" 2>&1; rc=$?
[ $rc -eq 1 ] && grep -q "crashed on this file" "$OUT/crash.txt" && ok || bad "a crashing assimp reader: rc $rc, $(cat "$OUT/crash.txt")"
# Inside a limited, unprivileged process (lodsmith-worker --task-memory-mb, a container's
# ulimits) the converter keeps the tighter limits it inherits: it used to fail trying to raise
# them ("cannot limit the converter's memory"). Needs root to drop to nobody, and a build nobody
# can run (a checkout under /root is not).
if [ "$(id -u)" = 0 ] && command -v setpriv > /dev/null &&
   setpriv --reuid=65534 --regid=65534 --clear-groups test -x "$LODSMITH"; then
  LIM=$(mktemp -d) && chmod 755 "$LIM" && cp "$M/Collada/duck.dae" "$M/Collada/duckCM.tga" "$LIM/" && chmod 644 "$LIM"/*
  # (An ASan build cannot run under an address-space limit: there the CPU-time limit alone.)
  VLIM="ulimit -v 4000000 &&"; grep -qa __asan_init "$LODSMITH" && VLIM=""
  setpriv --reuid=65534 --regid=65534 --clear-groups bash -c "$VLIM ulimit -t 200 && '$LODSMITH' info '$LIM/duck.dae'" > "$OUT/limited.txt" 2>&1 &&
    ok || bad "the converter under inherited limits: $(cat "$OUT/limited.txt")"
  rm -rf "$LIM"
fi
"$LODSMITH" sweep "$M/OBJ/box.obj" -o "$OUT/box_sweep" > /dev/null 2>&1 && ok || bad "sweep of a 12-triangle box"
[ -s "$OUT/box_sweep/lod3.glb" ] && node "$VALIDATE" "$OUT"/box_sweep/lod*.glb > /dev/null && ok || bad "the box sweep's LODs"
# The LODs are named after the asset, with the _LODn suffix importers group LODs by.
glb_check "$OUT/box_sweep/lods.glb" 'assert [n["name"] for n in j["nodes"][:4]] == ["box_LOD0", "box_LOD1", "box_LOD2", "box_LOD3"], j["nodes"]' && ok || bad "lods.glb's node names"
glb_check "$OUT/box_sweep/lod2.glb" 'assert [n["name"] for n in j["nodes"]] == ["box_LOD2"] and j["meshes"][0]["name"] == "box_LOD2", j["nodes"]' && ok || bad "lod2.glb's node name"
glb_check "$OUT/fbx_spider-lod2.glb" 'assert j["nodes"][0]["name"] == "spider_LOD2", j["nodes"]' && ok || bad "simplify's LOD node name"
# Material extensions reach the LODs with their textures (ClearCoatTest: five materials'
# clearcoat, three with a coat map); the coat normal map with no tangent space to use is named
# as dropped; valid.
"$LODSMITH" simplify "$M/glTF2/ClearCoat-glTF/ClearCoatTest.gltf" -o "$OUT/clearcoat.glb" --ratio 0.5 > /dev/null 2> "$OUT/clearcoat.err" && ok || bad "simplify of ClearCoatTest: $(cat "$OUT/clearcoat.err")"
glb_check "$OUT/clearcoat.glb" 'c = {m["name"]: m["extensions"]["KHR_materials_clearcoat"] for m in j["materials"] if "KHR_materials_clearcoat" in m.get("extensions", {})}
assert sorted(c) == ["BaseNorm_Coated", "Partial_Coated", "RoughVariations_Coated", "SharedNorm_Coated", "Simple_Coated"] and "KHR_materials_clearcoat" in j["extensionsUsed"], c
for name, key in (("Partial_Coated", "clearcoatTexture"), ("RoughVariations_Coated", "clearcoatRoughnessTexture"), ("SharedNorm_Coated", "clearcoatNormalTexture")):
    assert j["textures"][c[name][key]["index"]]["source"] < len(j["images"]), (name, c[name])' && ok || bad "ClearCoatTest's LOD lost its clearcoat"
grep -q "material 13 ('CoatNorm_Coated'): KHR_materials_clearcoat is dropped on primitive" "$OUT/clearcoat.err" && ok || bad "the coat normal map without a tangent space was not named: $(cat "$OUT/clearcoat.err")"
node "$VALIDATE" "$OUT/clearcoat.glb" > /dev/null && ok || bad "ClearCoatTest's LOD does not validate"
"$LODSMITH" info "$OUT/clearcoat.glb" 2>/dev/null | grep -q "'Partial_Coated': .*KHR_materials_clearcoat (clearcoatTexture [0-9]*)" && ok || bad "info does not list the carried clearcoat and its map"
# A normal-mapped asset with tangents and mirrored UVs (tests/client/normal_mapped.py): its LODs
# keep TANGENT, so the validator has no generated-tangent-space warning (it had, before tangents
# were carried): a sweep of the two methods that keep the original's surface and textures
# (voxel LODs are new surfaces with a baked base colour only), and meshopt alone.
python3 "$(dirname "$0")/normal_mapped.py" "$OUT/bumpy.gltf" && ok || bad "normal_mapped.py"
"$LODSMITH" sweep "$OUT/bumpy.gltf" -o "$OUT/bumpy_sweep" --methods direct,meshopt --score-grid 64 > /dev/null 2> "$OUT/bumpy.err" && ok || bad "sweep of the normal-mapped ball: $(cat "$OUT/bumpy.err")"
"$LODSMITH" simplify "$OUT/bumpy.gltf" -o "$OUT/bumpy_meshopt.glb" --ratio 0.25 --method meshopt > /dev/null 2>&1 && ok || bad "meshopt on the normal-mapped ball"
for f in "$OUT"/bumpy_sweep/lod1.glb "$OUT"/bumpy_sweep/lod2.glb "$OUT/bumpy_meshopt.glb"; do
  glb_check "$f" 'a = j["meshes"][0]["primitives"][0]["attributes"]; assert "TANGENT" in a and "normalTexture" in j["materials"][0], a' && ok || bad "$f lost its tangents"
done
[ -z "$(node "$VALIDATE" "$OUT/bumpy.gltf" "$OUT"/bumpy_sweep/lod*.glb "$OUT/bumpy_meshopt.glb" | grep -v '"errors":0,"warnings":0,')" ] && ok ||
  bad "the normal-mapped ball's LODs have validator errors or warnings: $(node "$VALIDATE" "$OUT"/bumpy_sweep/lod*.glb "$OUT/bumpy_meshopt.glb" | grep -v '"warnings":0,')"
# Rigid node animation without a skin (assimp's 64 boxes, each turned by its node): the sweep's
# LODs and lods.glb carry the 192 channels on an attachments skin; nothing is dropped; valid.
"$LODSMITH" sweep "$M/Collada/anims_with_full_rotations_between_keys.DAE" -o "$OUT/anim_sweep" --score-grid 64 > /dev/null 2> "$OUT/anim_sweep.err" && ok || bad "sweep of node-animated boxes: $(cat "$OUT/anim_sweep.err")"
! grep -q "dropped" "$OUT/anim_sweep.err" && ok || bad "the boxes' animation was dropped: $(cat "$OUT/anim_sweep.err")"
for f in lod1.glb lods.glb; do
  glb_check "$OUT/anim_sweep/$f" 'assert len(j["animations"]) == 1 and len(j["animations"][0]["channels"]) == 192 and len(j["skins"]) >= 1, (j.get("animations"), j.get("skins"))' && ok || bad "$f of the animated boxes has no animation"
done
node "$VALIDATE" "$OUT"/anim_sweep/*.glb > /dev/null && ok || bad "the animated boxes' LODs do not validate"

# Draco is really used (and required).
grep -q KHR_draco_mesh_compression "$OUT/OBJ_spider.obj.glb" && ok || bad "no Draco extension in output"

# Volumetric commands: voxelize writes a valid closed remesh; score's last line is the score.
"$LODSMITH" voxelize "$M/OBJ/WusonOBJ.obj" -o "$OUT/wuson_vox.glb" --grid 96 --close 1 > /dev/null 2>&1 && ok || bad "voxelize"
node "$VALIDATE" "$OUT/wuson_vox.glb" > /dev/null && ok || bad "voxelize output does not validate"
# voxelize reads textures for the materials it transfers, but a broken one does not stop a repair:
# the remesh is written, the warning names the texture.
mkdir -p "$OUT/badtex" && printf '\x89PNG\r\n\x1a\n but nothing more' > "$OUT/badtex/bad.png" && printf 'newmtl b\nmap_Kd bad.png\n' > "$OUT/badtex/b.mtl"
printf 'mtllib b.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\nvt 0 0\nusemtl b\nf 1/1 4/1 3/1 2/1\nf 5/1 6/1 7/1 8/1\nf 1/1 2/1 6/1 5/1\nf 2/1 3/1 7/1 6/1\nf 3/1 4/1 8/1 7/1\nf 4/1 1/1 5/1 8/1\n' > "$OUT/badtex/cube.obj"
"$LODSMITH" voxelize "$OUT/badtex/cube.obj" -o "$OUT/badtex/cube.glb" --grid 32 > /dev/null 2> "$OUT/badtex/err.txt" && grep -q "textures not read (.*bad.png" "$OUT/badtex/err.txt" && ok || bad "voxelize with a broken texture: $(cat "$OUT/badtex/err.txt")"
s=$("$LODSMITH" score "$M/OBJ/WusonOBJ.obj" "$M/OBJ/WusonOBJ.obj" --grid 128 | tail -1)
[ "$s" = "1.000000" ] && ok || bad "self score is $s, expected 1.000000"
s=$("$LODSMITH" score "$M/OBJ/WusonOBJ.obj" "$OUT/wuson_vox.glb" --grid 128 | tail -1)
python3 -c "import sys; v=float('$s'); sys.exit(0 if 0.9 < v < 1.0 else 1)" && ok || bad "remesh score $s not in (0.9, 1)"
"$LODSMITH" score "$M/OBJ/WusonOBJ.obj" "$OUT/wuson_vox.glb" --json | python3 -c 'import json,sys; j=json.load(sys.stdin); assert {"score","grid","both","only_original","only_candidate","seconds"} <= set(j)' && ok || bad "score --json fields"
"$LODSMITH" score "$M/OBJ/WusonOBJ.obj" "$M/invalid/empty.obj" > /dev/null 2>&1; [ $? -eq 1 ] && ok || bad "score of a bad candidate should exit 1"
"$LODSMITH" voxelize "$M/OBJ/WusonOBJ.obj" -o "$OUT/x.glb" --grid 5000 > /dev/null 2>&1; [ $? -eq 2 ] && ok || bad "grid 5000 should exit 2"

# OpenImageIO is loaded on the first image only (worker/io/oiio_codec.h): the binary does not link
# it, and a binary without its module still does mesh work and names the missing module for images.
ldd "$LODSMITH" | grep -q OpenImageIO && bad "lodsmith links OpenImageIO at start-up" || ok
mkdir -p "$OUT/alone" && cp "$LODSMITH" "$OUT/alone/lodsmith"
"$OUT/alone/lodsmith" convert "$M/PLY/Wuson.ply" -o "$OUT/alone/wuson.glb" > /dev/null 2>&1 && ok || bad "convert of an untextured mesh without the image module"
"$OUT/alone/lodsmith" convert "$M/glTF2/BoxTextured-glTF/BoxTextured.gltf" -o "$OUT/alone/box.glb" > /dev/null 2> "$OUT/alone/err.txt"
[ $? -eq 1 ] && grep -q "image support is not installed: no liblodsmith_oiio.so" "$OUT/alone/err.txt" && ok || bad "a missing image module: $(cat "$OUT/alone/err.txt")"

# Bad inputs: exit 1, quickly (no hang, no pathological work: under 5 s, where a refusal takes
# about 0.1 s, and up to a second for a sanitizer build's start-up on a busy 2-core machine;
# the fresh-machine run saw 1.1 s), the message names the file.
for f in "$M"/invalid/* "$M"/glTF2/IndexOutOfRange/*.gltf "$M"/glTF2/BoxWithInfinites-glTF-Binary/*.glb \
         "$M"/glTF2/wrongTypes/*.gltf "$M"/glTF2/MissingBin/*.gltf "$M"/glTF2/RecursiveNodes/*.gltf; do
  start=$(date +%s%N)
  timeout 10 "$LODSMITH" convert "$f" -o "$OUT/bad.glb" > /dev/null 2> "$OUT/err.txt"
  rc=$?
  ms=$(( ($(date +%s%N) - start) / 1000000 ))
  [ $rc -eq 1 ] && ok || bad "$f: exit $rc, expected 1"
  [ $ms -lt 5000 ] && ok || bad "$f: took $ms ms"
  grep -q "$(basename "$f")" "$OUT/err.txt" && ok || bad "$f: message does not name the file: $(cat "$OUT/err.txt")"
done
[ ! -e "$OUT/bad.glb" ] && ok || bad "a failed conversion left an output file"

# simplify: every method on the issue's real assets at 50/25/10% in one run each; one file per
# LOD, triangles at most the target (within the border/topology slack) and fewer per LOD;
# every output validates; textured inputs stay textured with direct and meshopt.
mkdir -p "$OUT/simplify"
for f in OBJ/WusonOBJ.obj OBJ/spider.obj glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb \
         glTF2/BoxTextured-glTF-Binary/BoxTextured.glb PLY/Wuson.ply; do
  name=$(basename "$f"); name=${name%.*}
  for m in direct meshopt; do
    if "$LODSMITH" simplify "$M/$f" -o "$OUT/simplify/$name-$m.glb" --ratio 0.5,0.25,0.1 --method $m --json > "$OUT/simplify/$name-$m.json" 2> "$OUT/err.txt"; then ok; else bad "simplify $m $f: $(cat "$OUT/err.txt")"; continue; fi
    python3 - "$OUT/simplify/$name-$m.json" <<'PY' && ok || bad "simplify $m $f: LOD counts"
import json, sys
j = json.load(open(sys.argv[1]))
t = [l["triangles"] for l in j["lods"]]
assert len(t) == 3 and t[0] >= t[1] >= t[2] and t[0] <= j["input_triangles"], t
PY
  done
done
"$LODSMITH" simplify "$M/OBJ/WusonOBJ.obj" -o "$OUT/simplify/wuson-voxel.glb" --ratio 0.25 --method voxel --voxel-grid 96 --close 1 > /dev/null 2>&1 && ok || bad "simplify voxel"
# An untextured CAD model of 34 materials: its voxel LOD keeps them (one primitive per distinct
# material it lies on), not glTF's default white metal.
"$LODSMITH" simplify "$M/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb" -o "$OUT/simplify/engine-voxel.glb" --ratio 0.05 --method voxel --voxel-grid 96 > /dev/null 2>&1 && ok || bad "simplify engine voxel"
"$LODSMITH" info --json "$OUT/simplify/engine-voxel.glb" | python3 -c 'import json,sys; j = json.load(sys.stdin); names = {m["name"] for m in j["materials"]}
assert len(j["materials"]) >= 4 and len(names) == len(j["materials"]) and all(n.startswith("Material_") for n in names), j["materials"]' && ok || bad "the engine voxel LOD lost its materials"
"$LODSMITH" voxelize "$M/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb" -o "$OUT/simplify/engine-remesh.glb" --grid 96 > /dev/null 2>&1 && ok || bad "voxelize engine"
"$LODSMITH" info --json "$OUT/simplify/engine-remesh.glb" | python3 -c 'import json,sys; j = json.load(sys.stdin); assert len(j["materials"]) >= 4, j["materials"]' && ok || bad "the engine remesh lost its materials"
"$LODSMITH" simplify "$M/OBJ/WusonOBJ.obj" -o "$OUT/simplify/wuson-count.glb" --triangles 500 > /dev/null 2>&1 && ok || bad "simplify --triangles"
[ "$(triangles "$OUT/simplify/wuson-count.glb")" -le 500 ] && ok || bad "simplify --triangles 500 gave more"
if node "$VALIDATE" "$OUT"/simplify/*.glb > "$OUT/validation.txt"; then ok; else bad "validator (simplify):"; grep -v '"errors":0' "$OUT/validation.txt"; fi
"$LODSMITH" info --json "$OUT/simplify/BoxTextured-direct-lod1.glb" | python3 -c 'import json,sys; assert len(json.load(sys.stdin)["textures"]) == 1' && ok || bad "direct lost the texture"
"$LODSMITH" info --json "$OUT/simplify/BoxTextured-meshopt-lod1.glb" | python3 -c 'import json,sys; assert len(json.load(sys.stdin)["textures"]) == 1' && ok || bad "meshopt lost the texture"
"$LODSMITH" simplify "$M/OBJ/spider.obj" -o "$OUT/x.glb" > /dev/null 2>&1; [ $? -eq 2 ] && ok || bad "simplify without a target should exit 2"
"$LODSMITH" simplify "$M/OBJ/spider.obj" -o "$OUT/x.glb" --ratio 0.5 --method bogus > /dev/null 2>&1; [ $? -eq 2 ] && ok || bad "unknown method should exit 2"
"$LODSMITH" simplify "$M/invalid/malformed.obj" -o "$OUT/x.glb" --ratio 0.5 > /dev/null 2>&1; [ $? -eq 1 ] && ok || bad "bad input to simplify should exit 1"

# sweep: a spec file plus flags; LOD files validate; report.json holds every candidate and the
# selected one is the best at its budget; the same run twice gives byte-identical LODs.
cat > "$OUT/spec.json" <<'JSON'
{"methods": ["DIRECT", "VOXEL", "MESHOPT"], "voxel": {"grid": 64, "open": [0, 1], "close": [0, 1]},
 "lods": [{"ratio": 0.5}, {"ratio": 0.1}], "curvePoints": 5, "scoreGrid": 128}
JSON
for run in a b; do
  "$LODSMITH" sweep "$M/OBJ/WusonOBJ.obj" -o "$OUT/sweep-$run" --spec "$OUT/spec.json" > "$OUT/sweep-$run.txt" 2>&1 && ok || bad "sweep run $run: $(cat "$OUT/sweep-$run.txt")"
done
python3 - "$OUT/sweep-a/report.json" <<'PY' && ok || bad "sweep report.json"
import json, sys
r = json.load(open(sys.argv[1]))
assert len(r["settings"]) == 6, r["settings"]           # direct, 4 voxel, meshopt
assert len(r["candidates"]) == 6 * 7, len(r["candidates"])  # 2 LODs + 5 curve targets each
assert len(r["input"]["sha256"]) == 64 and r["spec"]["scoreGrid"] == 128
assert set(r["versions"]) >= {"lodsmith", "draco", "meshoptimizer", "protobuf"}
for s in r["selected"]:
    at_budget = [c["score"] for c in r["candidates"] if c["lod"] == s["lod"]]
    assert s["score"] == max(at_budget), (s, max(at_budget))
PY
python3 - "$OUT/sweep-a/report.html" <<'PY' && ok || bad "sweep report.html"
import re, sys, xml.dom.minidom
h = open(sys.argv[1]).read()
svg = re.search(r"<svg.*?</svg>", h, re.S).group(0)
xml.dom.minidom.parseString(svg)              # well-formed
assert svg.count("<polyline") == 6            # one curve per setting
assert svg.count("<circle") == 2              # the selected LODs
assert not re.search(r'(src|href)="https?:|url\(https?:', h)  # offline: nothing fetched
assert h.count('src="data:image/png;base64,') == 3  # previews: the original and 2 LODs
PY
cmp -s "$OUT/sweep-a/lod1.glb" "$OUT/sweep-b/lod1.glb" && cmp -s "$OUT/sweep-a/lod2.glb" "$OUT/sweep-b/lod2.glb" && ok || bad "sweep is not deterministic"
glb_check "$OUT/sweep-a/lods.glb" '
assert "MSFT_lod" in j["extensionsUsed"]
assert j["nodes"][0]["extensions"]["MSFT_lod"]["ids"] == [1, 2]   # original + 2 LODs
cov = j["nodes"][0]["extras"]["MSFT_screencoverage"]
assert len(cov) == 3 and cov == sorted(cov, reverse=True), cov
assert len(j["meshes"]) == 3' && ok || bad "sweep lods.glb"
node "$VALIDATE" "$OUT"/sweep-a/*.glb > "$OUT/validation.txt" && ok || { bad "validator (sweep):"; grep -v '"errors":0' "$OUT/validation.txt"; }
echo '{"methods": ["NOPE"]}' > "$OUT/bad-spec.json"
"$LODSMITH" sweep "$M/OBJ/WusonOBJ.obj" -o "$OUT/sweep-bad" --spec "$OUT/bad-spec.json" > /dev/null 2>&1; [ $? -eq 2 ] && ok || bad "a bad spec should exit 2"
"$LODSMITH" sweep "$M/OBJ/WusonOBJ.obj" -o "$OUT/sweep-bad" --methods direct --voxel-grid 5000 --methods voxel > /dev/null 2>&1; [ $? -eq 2 ] && ok || bad "voxel grid 5000 should exit 2"
"$LODSMITH" sweep "$M/invalid/malformed.obj" -o "$OUT/sweep-bad" > /dev/null 2>&1; [ $? -eq 1 ] && ok || bad "sweep of a bad asset should exit 1"
# --lods mixes ratios (up to 1) and triangle counts (whole numbers above 1), as a build farm sets
# LOD budgets; anything else is a usage error naming the value.
"$LODSMITH" sweep "$M/OBJ/WusonOBJ.obj" -o "$OUT/sweep-counts" --methods direct,meshopt --lods 0.5,600,150 --score-grid 64 > /dev/null 2>&1 && ok || bad "sweep --lods with counts"
python3 - "$OUT/sweep-counts/report.json" <<'PY' && ok || bad "sweep --lods counts in report.json"
import json, sys
r = json.load(open(sys.argv[1]))
assert r["spec"]["lods"][0]["ratio"] == 0.5 and r["spec"]["lods"][1]["triangles"] in (600, "600"), r["spec"]["lods"]
s = sorted(r["selected"], key=lambda x: x["lod"])
assert [x["target"] for x in s[1:]] == [600, 150], s
assert all(x["triangles"] <= x["target"] for x in s), s
PY
for v in 2.5 0 -3 nan 1e13; do
  "$LODSMITH" sweep "$M/OBJ/WusonOBJ.obj" -o "$OUT/sweep-bad" --lods "0.5,$v" > "$OUT/lods-bad.txt" 2>&1; [ $? -eq 2 ] && grep -q "LOD budget\|triangle count" "$OUT/lods-bad.txt" && ok || bad "--lods 0.5,$v should exit 2 naming the value: $(cat "$OUT/lods-bad.txt")"
done
# A material name that is not UTF-8 (assimp's regr01.obj): the report, the LODs and the
# JSON output still are (the name's bad bytes become U+FFFD).
"$LODSMITH" sweep "$M/OBJ/regr01.obj" -o "$OUT/sweep-latin1" --methods direct --score-grid 64 --json > "$OUT/sweep-latin1.json" 2> "$OUT/sweep-latin1.err" && ok || bad "sweep of regr01.obj: $(tail -3 "$OUT/sweep-latin1.err")"
python3 -c 'import json, sys; json.load(open(sys.argv[1], encoding="utf-8")); json.load(open(sys.argv[2], encoding="utf-8"))' "$OUT/sweep-latin1/report.json" "$OUT/sweep-latin1.json" && ok || bad "regr01 report is not UTF-8 JSON"
# Its house stops above the 10% budget (its parts' floors): the one LOD over its budget is named
# on stderr and in report.json.
grep -q "warning: LOD 3 (lod3.glb): no candidate came down to its budget of 271 triangles; the selected one (direct) has" "$OUT/sweep-latin1.err" && ok || bad "regr01's LOD over its budget was not named: $(cat "$OUT/sweep-latin1.err")"
python3 -c 'import json, sys; s = json.load(open(sys.argv[1]))["selected"]; assert [x["within_budget"] for x in s] == [True, True, False] and all(x["within_budget"] == (x["triangles"] <= x["target"]) for x in s), s' "$OUT/sweep-latin1/report.json" && ok || bad "regr01's within_budget flags"
[ "$(grep -o "(over the budget)" "$OUT/sweep-latin1/report.html" | wc -l)" = 1 ] && ok || bad "regr01's report.html does not mark its one LOD over the budget"
node "$VALIDATE" "$OUT"/sweep-latin1/*.glb > "$OUT/validation.txt" && ok || { bad "validator (regr01):"; grep -v '"errors":0' "$OUT/validation.txt"; }
# Skinned assets stay skinned: every LOD of every method (and a baked one) carries the skeleton,
# joints, weights and animation, Draco-compressed or not, and validates. Khronos' SimpleSkin
# (assimp's test models) and a generated skinned arm (closed, so the voxel method has a volume, and
# with a hand parented to its elbow joint, which every LOD carries skinned to that joint).
skinned() { python3 -c '
import json, struct, sys
for f in sys.argv[1:]:
    b = open(f, "rb").read(); n = struct.unpack("<I", b[12:16])[0]; j = json.loads(b[20:20 + n])
    prims = [p for m in j["meshes"] for p in m["primitives"]]
    assert len(j.get("skins", [])) == 1 and len(j.get("animations", [])) == 1, f
    assert all("JOINTS_0" in p["attributes"] and "WEIGHTS_0" in p["attributes"] for p in prims), f
    assert all(n.get("skin") == 0 for n in j["nodes"] if "mesh" in n), f' "$@"; }
"$LODSMITH" simplify "$M/glTF2/simple_skin/simple_skin.gltf" -o "$OUT/skin.glb" --ratio 0.5 > /dev/null 2> "$OUT/skin.err" && ok || bad "simplify simple_skin"
[ ! -s "$OUT/skin.err" ] && ok || bad "simplify simple_skin warned: $(cat "$OUT/skin.err")"
"$LODSMITH" simplify "$M/glTF2/simple_skin/simple_skin.gltf" -o "$OUT/skin-plain.glb" --ratio 0.5 --no-draco > /dev/null 2>&1 && ok || bad "simplify simple_skin --no-draco"
skinned "$OUT/skin.glb" "$OUT/skin-plain.glb" && ok || bad "simple_skin's LOD lost its skin"
python3 "$(dirname "$0")/skinned_arm.py" "$OUT/arm.gltf" && ok || bad "skinned_arm.py"
"$LODSMITH" sweep "$OUT/arm.gltf" -o "$OUT/sweep-arm" --methods direct,voxel,meshopt --score-grid 64 > /dev/null 2> "$OUT/sweep-arm.err" && ok || bad "sweep arm.gltf: $(cat "$OUT/sweep-arm.err")"
python3 -c 'import json, sys; i = json.load(open(sys.argv[1]))["input"]; assert i["warnings"] == [] and (i["skins"], i["skinned_primitives"], i["animations"]) == (1, 2, 1), i' "$OUT/sweep-arm/report.json" && ok || bad "the arm's report: warnings or skin counts"
"$LODSMITH" simplify "$OUT/arm.gltf" -o "$OUT/arm-voxel.glb" --method voxel --voxel-grid 96 --ratio 0.2 > /dev/null 2>&1 && ok || bad "simplify arm --method voxel"
"$LODSMITH" simplify "$OUT/arm.gltf" -o "$OUT/arm-meshopt.glb" --method meshopt --ratio 0.2 > /dev/null 2>&1 && ok || bad "simplify arm --method meshopt"
"$LODSMITH" simplify "$OUT/arm.gltf" -o "$OUT/arm-baked.glb" --ratio 0.2 --texture bake > /dev/null 2>&1 && ok || bad "simplify arm --texture bake"
# A static mesh of the arm made elsewhere (here: voxelize) is skinned from the original by bake.
"$LODSMITH" voxelize "$OUT/arm.gltf" -o "$OUT/static-arm.glb" --grid 64 > /dev/null 2>&1 && ok || bad "voxelize arm"
"$LODSMITH" bake "$OUT/arm.gltf" "$OUT/static-arm.glb" -o "$OUT/arm-rebaked.glb" > "$OUT/rebake.txt" 2>&1 && grep -q "skinned from the original" "$OUT/rebake.txt" && ok || bad "bake did not skin: $(cat "$OUT/rebake.txt")"
skinned "$OUT"/sweep-arm/*.glb "$OUT"/arm-*.glb && ok || bad "an arm LOD lost its skin"
"$LODSMITH" info "$OUT/arm.gltf" --json | python3 -c 'import json, sys; j = json.load(sys.stdin); assert j["skins"] == [{"name": "", "joints": 2}] and j["skinned_primitives"] == 2 and j["animations"][0]["tracks"] == 1, j' && ok || bad "info --json skins"
"$LODSMITH" simplify "$OUT/arm.gltf" -o "$OUT/arm-direct.glb" --ratio 0.05 --no-draco > /dev/null 2>&1 && ok || bad "simplify arm"
"$LODSMITH" simplify "$OUT/arm.gltf" -o "$OUT/arm-rigid.glb" --ratio 0.05 --no-draco --skin-weight 0 > /dev/null 2>&1 && ok || bad "simplify arm --skin-weight 0"
! cmp -s "$OUT/arm-direct.glb" "$OUT/arm-rigid.glb" && ok || bad "--skin-weight changed nothing"
"$LODSMITH" sweep "$OUT/arm.gltf" -o "$OUT/sweep-arm-rigid" --methods direct --score-grid 48 --skin-weight 0 > /dev/null 2>&1 && ok || bad "sweep --skin-weight 0"
python3 -c 'import json, sys; s = json.load(open(sys.argv[1]))["spec"]; assert s["simplifier"]["skinWeight"] == 0, s' "$OUT/sweep-arm-rigid/report.json" && ok || bad "report.json spec.simplifier.skinWeight"
node "$VALIDATE" "$OUT/skin.glb" "$OUT/skin-plain.glb" "$OUT"/sweep-arm/*.glb "$OUT"/arm-*.glb > "$OUT/validation.txt" && ok || { bad "validator (skinned):"; grep -v '"errors":0' "$OUT/validation.txt"; }
# Morph targets (blend shapes) are carried into the LODs of every method, with their names,
# default weights and the animation of the weights, plain and Draco, with nothing to warn about.
morphed() {  # morphed FILE NAMES...: every primitive has one target per name, the mesh their names
  python3 -c 'import json, struct, sys
names = sys.argv[2].split(",")
d = open(sys.argv[1], "rb").read()
j = json.loads(d[20:20 + struct.unpack("<I", d[12:16])[0]])
for m in j["meshes"]:
    assert m["extras"]["targetNames"] == names and len(m["weights"]) == len(names), m
    for p in m["primitives"]:
        assert len(p["targets"]) == len(names), p
        for t in p["targets"]:
            assert j["accessors"][t["POSITION"]]["count"] == j["accessors"][p["attributes"]["POSITION"]]["count"], t
mesh_nodes = {i for i, n in enumerate(j["nodes"]) if "mesh" in n}
driven = {c["target"]["node"] for a in j["animations"] for c in a["channels"] if c["target"]["path"] == "weights"}
assert driven == mesh_nodes, (driven, mesh_nodes)' "$1" "$2"
}
python3 "$(dirname "$0")/morph_sphere.py" "$OUT/ball.gltf" && ok || bad "morph_sphere.py"
"$LODSMITH" info "$OUT/ball.gltf" --json | python3 -c 'import json, sys; m = json.load(sys.stdin)["morph_sets"]; assert m == [{"name": "ball", "targets": 2, "target_names": ["inflate", "squash"]}], m' && ok || bad "info --json morph_sets"
"$LODSMITH" simplify "$OUT/ball.gltf" -o "$OUT/ball-direct.glb" --ratio 0.5,0.1 > /dev/null 2> "$OUT/ball.err" && ok || bad "simplify ball: $(cat "$OUT/ball.err")"
[ ! -s "$OUT/ball.err" ] && ok || bad "simplify of the ball warned: $(cat "$OUT/ball.err")"
"$LODSMITH" simplify "$OUT/ball.gltf" -o "$OUT/ball-plain.glb" --ratio 0.1 --no-draco > /dev/null 2>&1 && ok || bad "simplify ball --no-draco"
"$LODSMITH" simplify "$OUT/ball.gltf" -o "$OUT/ball-meshopt.glb" --method meshopt --ratio 0.1 > /dev/null 2>&1 && ok || bad "simplify ball --method meshopt"
"$LODSMITH" simplify "$OUT/ball.gltf" -o "$OUT/ball-voxel.glb" --method voxel --voxel-grid 64 --ratio 0.2 > /dev/null 2>&1 && ok || bad "simplify ball --method voxel"
"$LODSMITH" sweep "$OUT/ball.gltf" -o "$OUT/sweep-ball" --methods direct,voxel --score-grid 48 > /dev/null 2> "$OUT/sweep-ball.err" && ok || bad "sweep ball: $(cat "$OUT/sweep-ball.err")"
python3 -c 'import json, sys; i = json.load(open(sys.argv[1]))["input"]; assert i["warnings"] == [] and i["animations"] == 1 and i["morph_sets"] == 1 and i["score_poses"] == 2, i' "$OUT/sweep-ball/report.json" && ok || bad "the ball's report: warnings, morph counts or poses"
for f in "$OUT"/ball-*.glb "$OUT"/sweep-ball/*.glb; do morphed "$f" inflate,squash && ok || bad "$f lost its morph targets"; done
# --morph-weight steers the simplifier (0: the targets are carried but ignored), flag and spec.
"$LODSMITH" simplify "$OUT/ball.gltf" -o "$OUT/ball-w1.glb" --ratio 0.05 --no-draco > /dev/null 2>&1 && ok || bad "simplify ball at 5%"
"$LODSMITH" simplify "$OUT/ball.gltf" -o "$OUT/ball-w0.glb" --ratio 0.05 --no-draco --morph-weight 0 > /dev/null 2>&1 && ok || bad "simplify ball --morph-weight 0"
! cmp -s "$OUT/ball-w1.glb" "$OUT/ball-w0.glb" && ok || bad "--morph-weight changed nothing"
"$LODSMITH" sweep "$OUT/ball.gltf" -o "$OUT/sweep-ball-w0" --methods direct --score-grid 48 --morph-weight 0 > /dev/null 2>&1 && ok || bad "sweep --morph-weight 0"
python3 -c 'import json, sys; s = json.load(open(sys.argv[1]))["spec"]; assert s["simplifier"]["morphWeight"] == 0, s' "$OUT/sweep-ball-w0/report.json" && ok || bad "report.json spec.simplifier.morphWeight"
# The voxel LOD's "inflate" is the original's: radial, 0.1 long, wherever its vertices are.
"$LODSMITH" convert "$OUT/ball-voxel.glb" -o "$OUT/ball-voxel-plain.glb" --no-draco > /dev/null 2>&1 && ok || bad "convert the voxel ball"
python3 -c 'import json, math, struct, sys
d = open(sys.argv[1], "rb").read()
jl = struct.unpack("<I", d[12:16])[0]
j = json.loads(d[20:20 + jl]); b = d[20 + jl + 8:]
def vec3(a):
    a = j["accessors"][a]; v = j["bufferViews"][a["bufferView"]]; o = v.get("byteOffset", 0) + a.get("byteOffset", 0)
    return [struct.unpack_from("<3f", b, o + 12 * i) for i in range(a["count"])]
p = j["meshes"][0]["primitives"][0]
pos, inf = vec3(p["attributes"]["POSITION"]), vec3(p["targets"][0]["POSITION"])
t = [0, 2, 0]  # the centre: the node translation is in the world-space positions
for q, dq in zip(pos, inf):
    r = [q[k] - t[k] for k in range(3)]; n = math.sqrt(sum(c * c for c in r))
    assert all(abs(dq[k] - 0.1 * r[k] / n) < 0.01 for k in range(3)), (q, dq)' "$OUT/ball-voxel-plain.glb" && ok || bad "the voxel LOD's inflate is not radial"
MORPH="$M/glTF2/glTF-Sample-Models/AnimatedMorphCube-glTF/AnimatedMorphCube.gltf"
"$LODSMITH" simplify "$MORPH" -o "$OUT/morph.glb" --ratio 0.5 > /dev/null 2>&1 && ok || bad "simplify AnimatedMorphCube"
python3 -c 'import json, struct, sys
d = open(sys.argv[1], "rb").read(); j = json.loads(d[20:20 + struct.unpack("<I", d[12:16])[0]])
assert [len(p["targets"]) for p in j["meshes"][0]["primitives"]] == [2] and j["meshes"][0]["weights"] == [0, 0], j["meshes"]
assert [c["target"]["path"] for c in j["animations"][0]["channels"]] == ["weights"], j["animations"]' "$OUT/morph.glb" && ok || bad "AnimatedMorphCube's LOD lost its targets or their animation"
node "$VALIDATE" "$OUT"/ball-*.glb "$OUT"/sweep-ball/*.glb "$OUT/morph.glb" > "$OUT/validation.txt" && ok || { bad "validator (morph targets):"; grep -v '"errors":0' "$OUT/validation.txt"; }
python3 -c 'import json, sys; assert json.load(open(sys.argv[1]))["input"]["warnings"] == []' "$OUT/sweep-a/report.json" && ok || bad "a static asset's report has warnings"
# An original with no inside (a flat card): every candidate scores 1, and the user is told the
# volumetric score cannot rank them (stderr, report.json); score says so too.
printf 'v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 0\nf 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\n' > "$OUT/card.obj"
"$LODSMITH" sweep "$OUT/card.obj" -o "$OUT/sweep-card" --score-grid 64 > /dev/null 2> "$OUT/sweep-card.err" && ok || bad "sweep card.obj"
grep -q "warning: the original encloses no volume" "$OUT/sweep-card.err" && ok || bad "sweep of a card did not warn: $(cat "$OUT/sweep-card.err")"
python3 -c 'import json, sys; i = json.load(open(sys.argv[1]))["input"]; assert i["score_reference"]["filled_voxels"] == 0 and any("no volume" in w for w in i["warnings"]), i' "$OUT/sweep-card/report.json" && ok || bad "card report.json"
python3 -c 'import json, sys; r = json.load(open(sys.argv[1]))["input"]["score_reference"]; assert r["filled_voxels"] > 0 and 0 <= r["rays_discarded"] <= r["rays_hit"], r' "$OUT/sweep-a/report.json" && ok || bad "WusonOBJ score_reference"
"$LODSMITH" score "$OUT/card.obj" "$OUT/card.obj" --grid 64 2>&1 >/dev/null | grep -q "encloses no volume" && ok || bad "score of a card did not warn"
# Its voxel setting has nothing to remesh: the sweep says so instead of leaving it out silently.
grep -q "warning: setting 'voxel g128 o0 c0' gave no candidates: its voxel remesh is empty" "$OUT/sweep-card.err" && ok || bad "sweep of a card did not say why voxel gave nothing: $(cat "$OUT/sweep-card.err")"
# A closed shell exported double-sided (WusonOBJ with every face again in the opposite order):
# counted both ways it encloses nothing, so the score and the voxel remesh count one of each face
# and say so; the LODs are selected by score, not surface distance.
awk '/^f /{ print; printf "f"; for (i = NF; i > 1; --i) printf " %s", $i; print ""; next } /^(mtllib|usemtl) /{ next } { print }' "$M/OBJ/WusonOBJ.obj" > "$OUT/wuson2s.obj"
"$LODSMITH" sweep "$OUT/wuson2s.obj" -o "$OUT/sweep-2s" --score-grid 64 --voxel-grid 64 > "$OUT/sweep-2s.out" 2> "$OUT/sweep-2s.err" && ok || bad "sweep wuson2s.obj"
grep -q "warning: 3732 triangles are reversed copies of others" "$OUT/sweep-2s.err" && ok || bad "the doubled shell's sweep did not say it counts one copy of each face: $(cat "$OUT/sweep-2s.err")"
! grep -q "encloses no volume\|remesh is empty" "$OUT/sweep-2s.err" && ok || bad "the doubled shell was found empty: $(cat "$OUT/sweep-2s.err")"
python3 -c 'import json, sys; r = json.load(open(sys.argv[1])); i = r["input"]["score_reference"]
assert i["reversed_copies_skipped"] == 3732 and i["filled_voxels"] > 0, i
assert r["selection_metric"] == "volume" and any(c["method"] == "voxel" for c in r["candidates"]), r["selection_metric"]' "$OUT/sweep-2s/report.json" && ok || bad "the doubled shell's report.json"
"$LODSMITH" score "$OUT/wuson2s.obj" "$M/OBJ/WusonOBJ.obj" --grid 64 2> "$OUT/score-2s.err" | tail -1 | grep -qx "1.000000" && ok || bad "the doubled shell against the single one does not score 1"
grep -q "reversed copies" "$OUT/score-2s.err" && ok || bad "score of the doubled shell did not say so: $(cat "$OUT/score-2s.err")"
"$LODSMITH" voxelize "$OUT/wuson2s.obj" -o "$OUT/wuson2s-vox.glb" --grid 64 > /dev/null 2> "$OUT/vox-2s.err" && ok || bad "voxelize wuson2s.obj: $(cat "$OUT/vox-2s.err")"
grep -q "3732 triangles are reversed copies of others" "$OUT/vox-2s.err" && ok || bad "voxelize of the doubled shell did not say so: $(cat "$OUT/vox-2s.err")"
"$LODSMITH" score "$M/OBJ/WusonOBJ.obj" "$OUT/wuson2s-vox.glb" --grid 64 2>/dev/null | tail -1 | awk '{ exit !($1 >= 0.95) }' && ok || bad "the doubled shell's remesh does not score 0.95 against WusonOBJ"
# A LOD that cannot reach its target says why (jaiqua's UV seams hold it at 175 triangles).
"$LODSMITH" simplify "$DATA/ogre/jaiqua.obj" -o "$OUT/jaiqua-far.glb" --ratio 0.02 > /dev/null 2> "$OUT/jaiqua-far.err" && ok || bad "simplify jaiqua to 2%"
grep -q "warning: LOD 1: [0-9]* triangles, above its target of 83: no collapse is left that keeps the topology, UV seams" "$OUT/jaiqua-far.err" && ok || bad "jaiqua above its target was not explained: $(cat "$OUT/jaiqua-far.err")"
# A double-sided card (every face again in the opposite order, as foliage is modelled): direct
# simplifies both sides, each still covering the card.
python3 - "$OUT/card2.obj" <<'PY'
import math, sys
n = 12
with open(sys.argv[1], "w") as f:
    for j in range(n + 1):
        for i in range(n + 1):
            f.write("v %f %f %f\n" % (i / n, j / n, 0.05 * math.sin(6 * i / n) * math.cos(4 * j / n)))
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i + 1; b = a + 1; c = a + n + 1; d = c + 1
            f.write("f %d %d %d\nf %d %d %d\nf %d %d %d\nf %d %d %d\n" % (a, b, d, a, d, c, a, d, b, a, c, d))
PY
"$LODSMITH" simplify "$OUT/card2.obj" -o "$OUT/card2.glb" --ratio 0.1 --json > "$OUT/card2.json" 2>&1 && ok || bad "simplify of a double-sided card: $(cat "$OUT/card2.json")"
python3 -c 'import json, sys; j = json.load(open(sys.argv[1])); assert j["simplifier"]["back_triangles"] == 288 and j["lods"][0]["triangles"] <= 58, j' "$OUT/card2.json" && ok || bad "the double-sided card did not simplify: $(cat "$OUT/card2.json")"
"$LODSMITH" score "$OUT/card2.obj" "$OUT/card2.glb" --grid 64 --surface --json 2>/dev/null | python3 -c 'import json, sys; s = json.load(sys.stdin)["surface"]; assert s["hausdorff_of_diagonal"] < 0.03, s' && ok || bad "the double-sided card's LOD strays from it (meshopt: 17% of the diagonal, direct 1.5%)"
node "$VALIDATE" "$OUT/card2.glb" > /dev/null && ok || bad "the double-sided card's LOD does not validate"
# Parts: the spider (STL: 18 parts, a body, an abdomen and leg segments) at 5%. Kept, every part
# sits at its floor (4 triangles each, 68 in all) and the body is a wreck (score 0.27 at 128^3,
# meshopt 0.57); with small parts removed whole the body keeps its shape.
"$LODSMITH" simplify "$M/STL/Spider_binary.stl" -o "$OUT/spider5.glb" --ratio 0.05 --json > "$OUT/spider5.json" 2> "$OUT/spider5.err" && ok || bad "simplify of the spider to 5%: $(cat "$OUT/spider5.json")"
python3 -c 'import json, sys; j = json.load(open(sys.argv[1])); s = j["simplifier"]; assert s["parts"] == 18 and s["parts_removed"] >= 1 and j["lods"][0]["triangles"] <= 72, j' "$OUT/spider5.json" && ok || bad "the spider's small parts were not removed: $(cat "$OUT/spider5.json")"
"$LODSMITH" score "$M/STL/Spider_binary.stl" "$OUT/spider5.glb" --grid 128 --json 2>/dev/null | python3 -c 'import json, sys; s = json.load(sys.stdin)["score"]; assert s > 0.6, s' && ok || bad "the spider's 5% LOD lost its body (score at or below 0.6)"
node "$VALIDATE" "$OUT/spider5.glb" > /dev/null && ok || bad "the spider's 5% LOD does not validate"
"$LODSMITH" simplify "$M/STL/Spider_binary.stl" -o "$OUT/spider5k.glb" --ratio 0.05 --keep-parts --json > "$OUT/spider5k.json" 2> "$OUT/spider5k.err" && ok || bad "simplify --keep-parts: $(cat "$OUT/spider5k.json")"
python3 -c 'import json, sys; j = json.load(open(sys.argv[1])); assert j["simplifier"]["parts_removed"] == 0 and j["lods"][0]["triangles"] == 68, j' "$OUT/spider5k.json" && ok || bad "--keep-parts removed a part: $(cat "$OUT/spider5k.json")"
# Repeated triangles: assimp's box_longline.obj lists its box's faces over and over (233 of its 244
# triangles repeat another). Named at import; direct simplifies what is left instead of locking
# every vertex on edges of many triangles, and the LOD validates.
"$LODSMITH" simplify "$M/OBJ/box_longline.obj" -o "$OUT/longline.glb" --ratio 0.5 --json > "$OUT/longline.json" 2> "$OUT/longline.err" && ok || bad "simplify of box_longline: $(cat "$OUT/longline.err")"
grep -q "233 triangles repeat another one" "$OUT/longline.err" && ok || bad "box_longline's repeated triangles are not named: $(cat "$OUT/longline.err")"
python3 -c 'import json, sys; j = json.load(open(sys.argv[1])); s = j["simplifier"]; assert s["repeated_triangles"] == 233 and s["locked"] == 0 and j["lods"][0]["triangles"] <= 11, j' "$OUT/longline.json" && ok || bad "box_longline did not simplify past its repeats: $(cat "$OUT/longline.json")"
node "$VALIDATE" "$OUT/longline.glb" > /dev/null && ok || bad "box_longline's LOD does not validate"
# ... and meshopt at 50% (122 triangles asked of the 11 left): meshopt_simplify aborted on it.
"$LODSMITH" simplify "$M/OBJ/box_longline.obj" -o "$OUT/longline-mo.glb" --ratio 0.5 --method meshopt > /dev/null 2>&1 && ok || bad "meshopt on box_longline failed (exit $?)"
"$LODSMITH" score "$M/STL/Spider_binary.stl" "$OUT/spider5k.glb" --grid 128 --json 2>/dev/null | python3 -c 'import json, sys; s = json.load(sys.stdin)["score"]; assert s < 0.4, s' && ok || bad "--keep-parts: the spider's 5% LOD should be the wreck every part at its floor leaves"
# --lock-border reaches meshopt too (it was dropped for --method meshopt before session 19): the
# open sphere's hole keeps its rim, so the LOD differs from the free one. The sweep's flags land in
# the spec (report.json) and its direct candidate keeps the spider's parts (68 triangles at their
# floors; removed, 26 at 2%).
"$LODSMITH" simplify "$M/STL/sphereWithHole.stl" -o "$OUT/hole-free.glb" --ratio 0.1 --method meshopt --no-draco > /dev/null 2>&1 \
  && "$LODSMITH" simplify "$M/STL/sphereWithHole.stl" -o "$OUT/hole-locked.glb" --ratio 0.1 --method meshopt --lock-border --no-draco > /dev/null 2>&1 && ok || bad "simplify --method meshopt --lock-border"
cmp -s "$OUT/hole-free.glb" "$OUT/hole-locked.glb" && bad "meshopt ignored --lock-border" || ok
"$LODSMITH" sweep "$M/STL/Spider_binary.stl" -o "$OUT/sweep-kept" --methods direct --lods 0.02 --score-grid 64 --keep-parts --lock-border > "$OUT/sweep-kept.txt" 2>&1 && ok || bad "sweep --keep-parts: $(cat "$OUT/sweep-kept.txt")"
python3 -c 'import json, sys; j = json.load(open(sys.argv[1])); s = j["spec"]["simplifier"]; assert s["keepParts"] and s["lockBorder"], s; assert j["candidates"][0]["triangles"] >= 68, j["candidates"][0]' "$OUT/sweep-kept/report.json" && ok || bad "sweep --keep-parts: not in the spec, or a part went"
# Hubs (a bicone whose apexes are in 40,000 triangles each): direct simplifies the rim and keeps
# them; meshopt (quadratic there) is skipped with the reason, and the sweep goes on.
python3 -c '
import math, sys
n = 40000
with open(sys.argv[1], "w") as f:
    f.write("v 0 0 1\nv 0 0 -1\n")
    for i in range(n): f.write("v %f %f 0\n" % (math.cos(2 * math.pi * i / n), math.sin(2 * math.pi * i / n)))
    for i in range(n):
        a, b = i + 3, (i + 1) % n + 3
        f.write("f 1 %d %d\nf 2 %d %d\n" % (a, b, b, a))' "$OUT/bicone.obj"
"$LODSMITH" sweep "$OUT/bicone.obj" -o "$OUT/sweep-bicone" --methods direct,meshopt --lods 0.1 --score-grid 64 > /dev/null 2> "$OUT/sweep-bicone.err" && ok || bad "sweep of a bicone: $(cat "$OUT/sweep-bicone.err")"
grep -q "warning: setting 'meshopt' gave no candidates: vertices in tens of thousands of triangles" "$OUT/sweep-bicone.err" && ok || bad "the bicone's meshopt setting was not explained: $(cat "$OUT/sweep-bicone.err")"
python3 -c 'import json, sys; s = json.load(open(sys.argv[1]))["selected"]; assert len(s) == 1 and s[0]["triangles"] == 8000 and s[0]["label"] == "direct", s' "$OUT/sweep-bicone/report.json" && ok || bad "bicone report.json"
"$LODSMITH" simplify "$OUT/bicone.obj" -o "$OUT/bicone-mo.glb" --ratio 0.1 --method meshopt > /dev/null 2> "$OUT/bicone-mo.err"; [ $? -ne 0 ] && grep -q "quadratic time" "$OUT/bicone-mo.err" && ok || bad "simplify --method meshopt of a bicone: $(cat "$OUT/bicone-mo.err")"
node "$VALIDATE" "$OUT/sweep-bicone/lod1.glb" > /dev/null && ok || bad "the bicone's LOD does not validate"
# score --surface: the surface distance as well (zero against itself, the WusonOBJ sweep's LOD
# a little off), the score still the last line.
"$LODSMITH" score "$OUT/card.obj" "$OUT/card.obj" --grid 64 --surface --json 2>/dev/null | python3 -c 'import json, sys; j = json.load(sys.stdin); assert j["surface"]["hausdorff"] < 1e-9 and j["score"] == 1, j' && ok || bad "score --surface of a card against itself"
"$LODSMITH" score "$M/OBJ/WusonOBJ.obj" "$OUT/sweep-a/lod2.glb" --grid 64 --surface > "$OUT/score-surface.txt" 2>&1 && grep -q "^surface distance: Hausdorff" "$OUT/score-surface.txt" && tail -1 "$OUT/score-surface.txt" | grep -Eq "^0\.[0-9]{6}$" && ok || bad "score --surface: $(cat "$OUT/score-surface.txt")"
python3 -c 'import json, subprocess, sys; j = json.loads(subprocess.check_output([sys.argv[1], "score", sys.argv[2], sys.argv[3], "--grid", "64", "--surface", "--json"])); s = j["surface"]; assert 0 < s["mean"] < s["hausdorff"] and s["hausdorff"] == max(s["original_to_candidate_max"], s["candidate_to_original_max"]), s' "$LODSMITH" "$M/OBJ/WusonOBJ.obj" "$OUT/sweep-a/lod2.glb" && ok || bad "score --surface --json"
# ... so the sweep ranks the card's candidates by surface distance instead, and says so; asked for
# the volumetric score it keeps it. A closed asset keeps the score; --rank-by surface cannot go
# with a min_score (a volumetric score).
grep -q "selected by mean surface distance instead" "$OUT/sweep-card.err" && ok || bad "sweep of a card did not say how it selected: $(cat "$OUT/sweep-card.err")"
python3 -c 'import json, sys; r = json.load(open(sys.argv[1])); assert r["selection_metric"] == "surface" and all("surface" in s for s in r["selected"]), r["selected"]' "$OUT/sweep-card/report.json" && ok || bad "card report.json selection_metric"
"$LODSMITH" sweep "$OUT/card.obj" -o "$OUT/sweep-card-volume" --score-grid 64 --rank-by volume > "$OUT/sweep-card-volume.out" 2> "$OUT/sweep-card-volume.err" && ok || bad "sweep --rank-by volume"
grep -q "encloses no volume" "$OUT/sweep-card-volume.err" && ! grep -q "surface distance" "$OUT/sweep-card-volume.err" "$OUT/sweep-card-volume.out" && ok || bad "--rank-by volume: $(cat "$OUT/sweep-card-volume.err")"
python3 -c 'import json, sys; assert json.load(open(sys.argv[1]))["selection_metric"] == "volume"' "$OUT/sweep-card-volume/report.json" && ok || bad "card --rank-by volume report.json"
python3 -c 'import json, sys; assert json.load(open(sys.argv[1]))["selection_metric"] == "volume"' "$OUT/sweep-a/report.json" && ok || bad "WusonOBJ was not ranked by its volumetric score"
# Fewest triangles within a distance (a fraction of the box diagonal), on any original.
"$LODSMITH" sweep "$M/OBJ/WusonOBJ.obj" -o "$OUT/sweep-dist" --methods direct,meshopt --lods 0.5 --score-grid 64 --select fewest --max-distance 0.05 > /dev/null 2>&1 && ok || bad "sweep --max-distance"
python3 -c 'import json, sys; r = json.load(open(sys.argv[1])); s = r["selected"][0]; assert r["selection_metric"] == "volume" and s["surface"]["hausdorff_of_diagonal"] <= 0.05 and s["triangles"] < r["input"]["triangles"] // 2, s' "$OUT/sweep-dist/report.json" && ok || bad "sweep --max-distance report.json"
"$LODSMITH" sweep "$OUT/card.obj" -o "$OUT/sweep-card-bad" --rank-by surface --select fewest --min-score 0.9 > /dev/null 2> "$OUT/sweep-card-bad.err"
[ $? -eq 2 ] && grep -q "FEWEST_TRIANGLES" "$OUT/sweep-card-bad.err" && ok || bad "--rank-by surface with --select fewest: $(cat "$OUT/sweep-card-bad.err")"
# A texture bound to a UV set its primitive lacks (assimp's texcoord_crash.gltf): the output is
# still valid glTF (that primitive's material goes untextured).
"$LODSMITH" convert "$M/glTF2/issue_3269/texcoord_crash.gltf" -o "$OUT/texcoord.glb" > /dev/null 2>&1 && ok || bad "convert texcoord_crash.gltf"
node "$VALIDATE" "$OUT/texcoord.glb" > "$OUT/validation.txt" && ok || { bad "validator (texcoord_crash):"; cat "$OUT/validation.txt"; }

# Texture transfer: a voxel LOD of a textured asset gets a baked texture (simplify --texture bake,
# lodsmith bake, sweep --texture bake); every output is textured and validates.
mkdir -p "$OUT/bake"
"$LODSMITH" simplify "$DATA/ogre/jaiqua.obj" -o "$OUT/bake/voxel.glb" --method voxel --voxel-grid 96 --close 1 --ratio 0.1 --texture bake --texture-size 256 > /dev/null 2>&1 && ok || bad "simplify --texture bake"
"$LODSMITH" simplify "$DATA/ogre/jaiqua.obj" -o "$OUT/bake/plain.glb" --method voxel --voxel-grid 96 --ratio 0.1 > /dev/null 2>&1 && ok || bad "simplify voxel (for bake)"
"$LODSMITH" bake "$DATA/ogre/jaiqua.obj" "$OUT/bake/plain.glb" -o "$OUT/bake/baked.glb" --texture-size 256 > /dev/null 2>&1 && ok || bad "lodsmith bake"
"$LODSMITH" sweep "$DATA/ogre/jaiqua.obj" -o "$OUT/bake/sweep" --methods voxel --voxel-grid 64 --lods 0.25 --score-grid 96 --texture bake --texture-size 256 > /dev/null 2>&1 && ok || bad "sweep --texture bake"
# --grid-colors: the colours from the colour grid alone (METHOD step 6 as written), said so; the
# atlas differs from the one read off the surface, on the same unwrap (same size and charts).
"$LODSMITH" bake "$DATA/ogre/jaiqua.obj" "$OUT/bake/plain.glb" -o "$OUT/bake/baked-grid.glb" --texture-size 256 --grid-colors > "$OUT/bake/grid.txt" 2>&1 && grep -q "colours from the colour grid 128^3" "$OUT/bake/grid.txt" && ok || bad "lodsmith bake --grid-colors: $(cat "$OUT/bake/grid.txt")"
"$LODSMITH" bake "$DATA/ogre/jaiqua.obj" "$OUT/bake/plain.glb" -o "$OUT/bake/baked-surface.glb" --texture-size 256 > "$OUT/bake/surface.txt" 2>&1 && grep -q "colours read off its surface" "$OUT/bake/surface.txt" && ok || bad "lodsmith bake: $(cat "$OUT/bake/surface.txt")"
[ "$(grep -o '[0-9]*x[0-9]* atlas ([0-9]* charts' "$OUT/bake/grid.txt")" = "$(grep -o '[0-9]*x[0-9]* atlas ([0-9]* charts' "$OUT/bake/surface.txt")" ] && ! cmp -s "$OUT/bake/baked-grid.glb" "$OUT/bake/baked-surface.glb" && ok || bad "--grid-colors should change the colours only"
"$LODSMITH" sweep "$DATA/ogre/jaiqua.obj" -o "$OUT/bake/sweep-grid" --methods voxel --voxel-grid 64 --lods 0.25 --score-grid 96 --texture bake --texture-size 256 --grid-colors > /dev/null 2>&1 && python3 -c 'import json,sys; assert json.load(open(sys.argv[1]))["spec"]["gridColors"] is True' "$OUT/bake/sweep-grid/report.json" && ok || bad "sweep --grid-colors"
# Every textured test asset baked after 50% and 10% simplification (one progressive run each), at
# a 256-texel atlas: the default size, on the same assets, is Bake.RealTexturedAssetsBakeAfter50And10PercentSimplification's.
for a in "$DATA/ogre/jaiqua.obj" "$DATA/ogre/fish.obj" "$DATA/ogre/penguin.obj" "$M/OBJ/spider.obj" "$M/glTF2/BoxTextured-glTF-Binary/BoxTextured.glb" "$M/glTF2/BoxTextured-glTF/BoxTextured.gltf"; do
  name=$(basename "$a"); name=${name%.*}
  "$LODSMITH" simplify "$a" -o "$OUT/bake/asset-$name.glb" --ratio 0.5,0.1 --texture bake --texture-size 256 > /dev/null 2>&1 && ok || bad "simplify --texture bake $a"
  for i in 1 2; do
    "$LODSMITH" info --json "$OUT/bake/asset-$name-lod$i.glb" | python3 -c 'import json,sys; j = json.load(sys.stdin); assert len(j["textures"]) == 2, j["textures"]' && ok || bad "$name lod$i is not textured (colours and normals)"
  done
done
# A material's other values are baked where they vary: ClearCoatTest's 20 materials differ in
# metallic, roughness and emission, so its baked LOD has an ORM and an emissive texture too.
"$LODSMITH" simplify "$M/glTF2/ClearCoat-glTF/ClearCoatTest.gltf" -o "$OUT/bake/clearcoat.glb" --ratio 0.25 --texture bake --texture-size 256 > /dev/null 2>&1 && ok || bad "simplify ClearCoatTest --texture bake"
"$LODSMITH" info --json "$OUT/bake/clearcoat.glb" | python3 -c 'import json,sys; m = json.load(sys.stdin)["materials"][0]["maps"]
assert sorted(x["map"] for x in m) == ["emissive", "metallic-roughness", "normal"], m' && ok || bad "ClearCoatTest's baked material maps"
"$LODSMITH" bake "$M/glTF2/ClearCoat-glTF/ClearCoatTest.gltf" "$OUT/bake/clearcoat.glb" -o "$OUT/bake/clearcoat-again.glb" --texture-size 256 > "$OUT/bake/cc.txt" 2>&1 && grep -q "colours, normals, occlusion-roughness-metallic and emission of" "$OUT/bake/cc.txt" && ok || bad "lodsmith bake ClearCoatTest: $(cat "$OUT/bake/cc.txt")"
# --texture-format jpeg: the baked atlas is embedded as JPEG (bake and sweep).
"$LODSMITH" bake "$DATA/ogre/jaiqua.obj" "$OUT/bake/plain.glb" -o "$OUT/bake/baked-jpeg.glb" --texture-format jpeg > /dev/null 2>&1 && ok || bad "lodsmith bake --texture-format jpeg"
"$LODSMITH" sweep "$DATA/ogre/jaiqua.obj" -o "$OUT/bake/sweep-jpeg" --methods voxel --voxel-grid 64 --lods 0.25 --score-grid 96 --texture-format jpeg > /dev/null 2>&1 && ok || bad "sweep --texture-format jpeg"
for f in "$OUT/bake/baked-jpeg.glb" "$OUT/bake/sweep-jpeg/lod1.glb"; do
  glb_check "$f" 'assert [i["mimeType"] for i in j["images"]] == ["image/jpeg"] * 2, j["images"]' && ok || bad "$f: the baked atlases are not JPEG"
done
for f in "$OUT/bake/voxel.glb" "$OUT/bake/baked.glb" "$OUT/bake/sweep/lod1.glb"; do
  "$LODSMITH" info --json "$f" | python3 -c 'import json,sys; j = json.load(sys.stdin); assert len(j["textures"]) == 2, j["textures"]' && ok || bad "$f is not textured"
  # The second is a normal map of the original's shading, in the tangent frame the LOD carries.
  glb_check "$f" 'm = j["materials"][0]; assert "normalTexture" in m, m
assert all("TANGENT" in p["attributes"] for me in j["meshes"] for p in me["primitives"]), j["meshes"]' && ok || bad "$f has no normal map or no tangents"
done
# --no-normal-map: colours only, no tangents (bake, simplify --texture bake, sweep).
"$LODSMITH" bake "$DATA/ogre/jaiqua.obj" "$OUT/bake/plain.glb" -o "$OUT/bake/colours-only.glb" --texture-size 256 --no-normal-map > /dev/null 2>&1 && ok || bad "bake --no-normal-map"
"$LODSMITH" simplify "$DATA/ogre/penguin.obj" -o "$OUT/bake/penguin-colours-only.glb" --ratio 0.5 --texture bake --texture-size 256 --no-normal-map > /dev/null 2>&1 && ok || bad "simplify --texture bake --no-normal-map"
"$LODSMITH" sweep "$DATA/ogre/jaiqua.obj" -o "$OUT/bake/sweep-colours-only" --methods voxel --voxel-grid 64 --lods 0.25 --score-grid 96 --texture-size 256 --no-normal-map > /dev/null 2>&1 && ok || bad "sweep --no-normal-map"
for f in "$OUT/bake/colours-only.glb" "$OUT/bake/penguin-colours-only.glb" "$OUT/bake/sweep-colours-only/lod1.glb"; do
  glb_check "$f" 'assert len(j["textures"]) == 1 and "normalTexture" not in j["materials"][0], j["materials"]
assert not any("TANGENT" in p["attributes"] for me in j["meshes"] for p in me["primitives"]), j["meshes"]' && ok || bad "$f: --no-normal-map still has a normal map or tangents"
done
python3 -c 'import json,sys; assert json.load(open(sys.argv[1]))["spec"]["noNormalMap"] is True' "$OUT/bake/sweep-colours-only/report.json" && ok || bad "report.json does not record no_normal_map"
# An untextured original (Wuson.ply) swept with --texture bake: its LODs get a normal map of its
# shading (and a colour atlas of its material colour), and validate.
"$LODSMITH" sweep "$M/PLY/Wuson.ply" -o "$OUT/bake/sweep-untextured" --methods direct --lods 0.1 --score-grid 96 --texture bake --texture-size 256 > /dev/null 2>&1 && ok || bad "sweep --texture bake of an untextured original"
glb_check "$OUT/bake/sweep-untextured/lod1.glb" 'assert "normalTexture" in j["materials"][0], j["materials"]
assert all("TANGENT" in p["attributes"] for me in j["meshes"] for p in me["primitives"]), j["meshes"]' && ok || bad "the untextured original's baked LOD has no normal map"
node "$VALIDATE" "$OUT/bake/sweep-untextured/lod1.glb" | grep -q '"errors":0,"warnings":0' && ok || bad "the untextured original's baked LOD has validator errors or warnings"
if node "$VALIDATE" "$OUT"/bake/*.glb "$OUT"/bake/sweep/*.glb "$OUT"/bake/sweep-jpeg/*.glb "$OUT"/bake/sweep-colours-only/*.glb > "$OUT/validation.txt"; then ok; else bad "validator (bake):"; grep -v '"errors":0' "$OUT/validation.txt"; fi
# Voxel and baked LODs are new surfaces without the original's normals: they get their own (a
# viewer shades a primitive without NORMAL flat).
for f in "$OUT/wuson_vox.glb" "$OUT/simplify/wuson-voxel.glb" "$OUT/bake/voxel.glb" "$OUT/bake/plain.glb" "$OUT/bake/baked.glb" "$OUT/bake/sweep/lod1.glb"; do
  glb_check "$f" 'assert all("NORMAL" in p["attributes"] for m in j["meshes"] for p in m["primitives"]), j["meshes"]' && ok || bad "$f has no normals"
done

# A scan in survey coordinates (WusonOBJ moved 4,500 km east and 5,600 km north; float positions
# there are half a metre apart): simplified and swept in place, each LOD as detailed as the
# original's own near the origin, the offset in the node's translation.
mkdir -p "$OUT/far"
python3 -c 'import sys
with open(sys.argv[2], "w") as out:
    for line in open(sys.argv[1]):
        w = line.split()
        if w and w[0] == "v":
            line = "v %.6f %.6f %.6f\n" % (float(w[1]) + 4500000.25, float(w[2]) + 5600000.5, float(w[3]) + 120)
        elif w and w[0] == "mtllib":
            continue
        out.write(line)' "$M/OBJ/WusonOBJ.obj" "$OUT/far/wuson.obj"
"$LODSMITH" info --json "$OUT/far/wuson.obj" | python3 -c 'import json,sys; j=json.load(sys.stdin); o=j["origin"]; b=j["bounds"]
assert abs(o[0] - 4500000) < 5 and abs(o[1] - 5600000) < 5, o
assert 4499990 < b["min"][0] < b["max"][0] < 4500010, b' && ok || bad "info does not give the far scan's origin and world bounds"
"$LODSMITH" simplify "$OUT/far/wuson.obj" -o "$OUT/far/lod.glb" --ratio 0.25 > /dev/null 2>&1 && ok || bad "simplify of the far scan"
"$LODSMITH" simplify "$OUT/far/wuson.obj" -o "$OUT/far/plain-lod.glb" --ratio 0.25 --no-draco > /dev/null 2>&1 && ok || bad "simplify --no-draco of the far scan"
sed '/^mtllib/d' "$M/OBJ/WusonOBJ.obj" > "$OUT/far/near.obj"
"$LODSMITH" simplify "$OUT/far/near.obj" -o "$OUT/far/near-lod.glb" --ratio 0.25 > /dev/null 2>&1 && ok || bad "simplify of the near scan"
# The far LOD moved back by the offset (node translation + positions, in double), as an OBJ.
python3 -c 'import json, struct, sys
d = open(sys.argv[1], "rb").read()
n = struct.unpack("<I", d[12:16])[0]
j = json.loads(d[20:20 + n])
binary = d[20 + n + 8:]
def read(a, fmt, size):
    acc = j["accessors"][a]; view = j["bufferViews"][acc["bufferView"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    width = {"VEC3": 3, "SCALAR": 1}[acc["type"]]
    return [struct.unpack_from("<" + fmt * width, binary, start + size * width * i) for i in range(acc["count"])]
node = [x for x in j["nodes"] if "mesh" in x][0]
t = node.get("translation", [0, 0, 0])
offset = (4500000.25, 5600000.5, 120)
with open(sys.argv[2], "w") as out:
    base = 1
    for prim in j["meshes"][node["mesh"]]["primitives"]:
        pos = read(prim["attributes"]["POSITION"], "f", 4)
        kind = j["accessors"][prim["indices"]]["componentType"]
        idx = read(prim["indices"], {5121: "B", 5123: "H", 5125: "I"}[kind], {5121: 1, 5123: 2, 5125: 4}[kind])
        for p in pos:
            out.write("v %.9f %.9f %.9f\n" % tuple(t[k] + p[k] - offset[k] for k in range(3)))
        for i in range(0, len(idx), 3):
            out.write("f %d %d %d\n" % (idx[i][0] + base, idx[i + 1][0] + base, idx[i + 2][0] + base))
        base += len(pos)' "$OUT/far/plain-lod.glb" "$OUT/far/moved-back.obj" && ok || bad "reading the far LOD"
far_score=$("$LODSMITH" score "$OUT/far/near.obj" "$OUT/far/moved-back.obj" --grid 128 2>/dev/null | tail -1)
near_score=$("$LODSMITH" score "$OUT/far/near.obj" "$OUT/far/near-lod.glb" --grid 128 2>/dev/null | tail -1)
python3 -c "import sys; sys.exit(0 if float('$far_score') > float('$near_score') - 0.01 and float('$near_score') > 0.9 else 1)" && ok || bad "the far scan's LOD, moved back, scores $far_score against the original, the near one's LOD $near_score"
"$LODSMITH" sweep "$OUT/far/wuson.obj" -o "$OUT/far/sweep" --methods direct,voxel --lods 0.25 --score-grid 96 > /dev/null 2>&1 && ok || bad "sweep of the far scan"
for f in "$OUT/far/lod.glb" "$OUT/far/sweep/lod1.glb" "$OUT/far/sweep/lods.glb"; do
  glb_check "$f" 'assert all(abs(n["translation"][0] - 4500000) < 5 and abs(n["translation"][1] - 5600000) < 5 for n in j["nodes"] if "mesh" in n), j["nodes"]' && ok || bad "$f: the mesh nodes do not carry the far origin"
  node "$VALIDATE" "$f" | grep -q '"errors":0,"warnings":0' && ok || bad "$f has validator errors or warnings"
done
s=$("$LODSMITH" score "$OUT/far/wuson.obj" "$OUT/far/sweep/lod1.glb" --grid 128 2>/dev/null | tail -1)
python3 -c "import sys; sys.exit(0 if float('$s') > 0.9 else 1)" && ok || bad "the far sweep's LOD scores $s against its original"

# Usage errors exit 2; --help exits 0 and explains every flag.
"$LODSMITH" > /dev/null 2>&1; [ $? -eq 2 ] && ok || bad "no subcommand should exit 2"
"$LODSMITH" convert > /dev/null 2>&1; [ $? -eq 2 ] && ok || bad "missing input should exit 2"
"$LODSMITH" convert "$M/OBJ/spider.obj" -o "$OUT/x.glb" --draco-position-bits 99 > /dev/null 2>&1; [ $? -eq 2 ] && ok || bad "bits out of range should exit 2"
"$LODSMITH" convert "$M/OBJ/spider.obj" -o "$OUT/x.glb" --bogus > /dev/null 2>&1; [ $? -eq 2 ] && ok || bad "unknown flag should exit 2"
help=$("$LODSMITH" convert --help); [ $? -eq 0 ] && ok || bad "--help should exit 0"
for flag in --no-draco --draco-position-bits --draco-normal-bits --draco-texcoord-bits --draco-color-bits --draco-level; do
  echo "$help" | grep -q -- "$flag" && ok || bad "--help does not explain $flag"
done

echo "cli: $pass passed, $fail failed"
[ $fail -eq 0 ]
