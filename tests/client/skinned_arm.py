#!/usr/bin/env python3
"""Writes a skinned, animated glTF for the CLI test: a closed tube (radius 0.1, y from 0 to 2,
capped) bound to a shoulder joint at the origin and an elbow joint at y = 1, the elbow's weight
rising smoothly over y in [0.85, 1.15], an animation bending the elbow by 90 degrees, and a
static "hand" (a box) below the elbow's node, as exporters write a prop parented to a bone.
Usage: skinned_arm.py OUT.gltf [RINGS SLICES]"""
import base64, json, math, struct, sys

out = sys.argv[1]
rings = int(sys.argv[2]) if len(sys.argv) > 2 else 61
slices = int(sys.argv[3]) if len(sys.argv) > 3 else 24
pos, joints, weights, idx = [], [], [], []

def add(x, y, z):
    pos.append((x, y, z))
    t = min(max((y - 0.85) / 0.3, 0.0), 1.0)
    w = t * t * (3 - 2 * t)
    joints.append((0, 1, 0, 0) if 0 < w < 1 else ((0, 0, 0, 0) if w <= 0 else (1, 0, 0, 0)))
    weights.append((1 - w, w, 0, 0) if 0 < w < 1 else (1, 0, 0, 0))

for r in range(rings):
    for k in range(slices):
        a = 2 * math.pi * k / slices
        add(0.1 * math.cos(a), 2.0 * r / (rings - 1), 0.1 * math.sin(a))
bottom = len(pos)
add(0, 0, 0)
add(0, 2, 0)
for r in range(rings - 1):
    for k in range(slices):
        a, b = r * slices + k, r * slices + (k + 1) % slices
        idx += [a, a + slices, b, b, a + slices, b + slices]
top = (rings - 1) * slices
for k in range(slices):
    idx += [bottom, k, (k + 1) % slices, bottom + 1, top + (k + 1) % slices, top + k]

# The hand: a 0.16 box centred 1.1 above the elbow (its node's translation), 24 corners.
box_pos, box_idx = [], []
for axis in range(3):
    for side in (0, 1):
        u, v = (axis + 1) % 3, (axis + 2) % 3
        base = len(box_pos)
        for j in (0, 1):
            for i in (0, 1):
                q = [0.0, 0.0, 0.0]
                q[axis], q[u], q[v] = (side - 0.5) * 0.16, (i - 0.5) * 0.16, (j - 0.5) * 0.16
                box_pos.append(tuple(q))
        box_idx += [base, base + 1, base + 3, base, base + 3, base + 2] if side else [base, base + 3, base + 1, base, base + 2, base + 3]

blobs = [
    b"".join(struct.pack("<I", i) for i in idx),
    b"".join(struct.pack("<3f", *p) for p in pos),
    b"".join(struct.pack("<4B", *j) for j in joints),
    b"".join(struct.pack("<4f", *w) for w in weights),
    struct.pack("<16f", *[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]) +
    struct.pack("<16f", *[1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, -1, 0, 1]),
    struct.pack("<3f", 0, 1, 2),
    struct.pack("<12f", 0, 0, 0, 1, 0, 0, 0.7071068, 0.7071068, 0, 0, 0, 1),
    b"".join(struct.pack("<H", i) for i in box_idx),
    b"".join(struct.pack("<3f", *p) for p in box_pos),
]
views, offset, data = [], 0, b""
for b in blobs:
    views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(b)})
    data += b
    offset += len(b)
n = len(pos)
gltf = {
    "asset": {"version": "2.0"},
    "scenes": [{"nodes": [0, 1]}],
    "nodes": [{"name": "arm", "mesh": 0, "skin": 0}, {"name": "shoulder", "children": [2]},
              {"name": "elbow", "translation": [0, 1, 0], "children": [3]},
              {"name": "hand", "mesh": 1, "translation": [0, 1.1, 0]}],
    "meshes": [{"name": "arm", "primitives": [{"attributes": {"POSITION": 1, "JOINTS_0": 2, "WEIGHTS_0": 3}, "indices": 0}]},
               {"name": "hand", "primitives": [{"attributes": {"POSITION": 8}, "indices": 7}]}],
    "skins": [{"joints": [1, 2], "inverseBindMatrices": 4}],
    "animations": [{"name": "bend", "channels": [{"sampler": 0, "target": {"node": 2, "path": "rotation"}}],
                    "samplers": [{"input": 5, "output": 6}]}],
    "accessors": [
        {"bufferView": 0, "componentType": 5125, "count": len(idx), "type": "SCALAR"},
        {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3",
         "min": [min(p[c] for p in pos) for c in range(3)], "max": [max(p[c] for p in pos) for c in range(3)]},
        {"bufferView": 2, "componentType": 5121, "count": n, "type": "VEC4"},
        {"bufferView": 3, "componentType": 5126, "count": n, "type": "VEC4"},
        {"bufferView": 4, "componentType": 5126, "count": 2, "type": "MAT4"},
        {"bufferView": 5, "componentType": 5126, "count": 3, "type": "SCALAR", "min": [0], "max": [2]},
        {"bufferView": 6, "componentType": 5126, "count": 3, "type": "VEC4"},
        {"bufferView": 7, "componentType": 5123, "count": len(box_idx), "type": "SCALAR"},
        {"bufferView": 8, "componentType": 5126, "count": len(box_pos), "type": "VEC3",
         "min": [-0.08] * 3, "max": [0.08] * 3},
    ],
    "bufferViews": views,
    "buffers": [{"byteLength": len(data), "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}],
}
with open(out, "w") as f:
    json.dump(gltf, f)
