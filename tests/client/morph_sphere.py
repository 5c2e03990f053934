#!/usr/bin/env python3
"""Writes a glTF test asset with morph targets: a UV sphere (radius 1, 24 x 48) with two targets,
"inflate" (every vertex 0.1 further out along its normal) and "squash" (y halved, x and z 1.25x),
their names in mesh.extras.targetNames, default weights [0.5, 0], normal displacements for
"inflate" (none: a radial push keeps the normals) and "squash", and an animation of the weights.
Usage: morph_sphere.py OUT.gltf"""
import base64, json, math, struct, sys

stacks, slices = 24, 48
pos, nrm, inflate, squash, squash_n = [], [], [], [], []
for i in range(stacks + 1):
    t = math.pi * i / stacks
    for k in range(slices + 1):
        a = 2 * math.pi * k / slices
        p = (math.sin(t) * math.cos(a), math.cos(t), math.sin(t) * math.sin(a))
        pos.append(p)
        nrm.append(p)
        inflate.append(tuple(0.1 * c for c in p))
        squash.append((0.25 * p[0], -0.5 * p[1], 0.25 * p[2]))
        # the squashed ellipsoid's normal (x/1.25^2, y/0.5^2, z/1.25^2) normalized, minus the base's
        g = (p[0] / 1.5625, p[1] / 0.25, p[2] / 1.5625)
        l = math.sqrt(sum(c * c for c in g)) or 1
        squash_n.append(tuple(g[c] / l - p[c] for c in range(3)))
idx = []
for i in range(stacks):
    for k in range(slices):
        a, b = i * (slices + 1) + k, i * (slices + 1) + k + 1
        c, d = a + slices + 1, b + slices + 1
        if i != 0: idx += [a, b, c]
        if i != stacks - 1: idx += [b, d, c]
times, weights = [0.0, 1.0, 2.0], [0.5, 0.0, 0.0, 1.0, 0.5, 0.0]
blobs = [b"".join(struct.pack("<3f", *v) for v in arr) for arr in (pos, nrm, inflate, squash, squash_n)]
blobs.append(struct.pack("<%dI" % len(idx), *idx))
blobs.append(struct.pack("<3f", *times))
blobs.append(struct.pack("<6f", *weights))
buf, views = b"", []
for b in blobs:
    views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": len(b)})
    buf += b + b"\0" * (-len(b) % 4)
def mm(arr):
    return {"min": [min(v[c] for v in arr) for c in range(3)], "max": [max(v[c] for v in arr) for c in range(3)]}
n = len(pos)
acc = [dict({"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3"}, **mm(pos)),
       {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3"},
       dict({"bufferView": 2, "componentType": 5126, "count": n, "type": "VEC3"}, **mm(inflate)),
       dict({"bufferView": 3, "componentType": 5126, "count": n, "type": "VEC3"}, **mm(squash)),
       {"bufferView": 4, "componentType": 5126, "count": n, "type": "VEC3"},
       {"bufferView": 5, "componentType": 5125, "count": len(idx), "type": "SCALAR"},
       {"bufferView": 6, "componentType": 5126, "count": 3, "type": "SCALAR", "min": [0.0], "max": [2.0]},
       {"bufferView": 7, "componentType": 5126, "count": 6, "type": "SCALAR"}]
gltf = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "ball", "mesh": 0, "translation": [0, 2, 0]}],
        "meshes": [{"name": "ball", "weights": [0.5, 0.0], "extras": {"targetNames": ["inflate", "squash"]},
                    "primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 5,
                                    "targets": [{"POSITION": 2}, {"POSITION": 3, "NORMAL": 4}]}]}],
        "animations": [{"name": "breathe", "samplers": [{"input": 6, "output": 7}],
                        "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}]}],
        "accessors": acc, "bufferViews": views,
        "buffers": [{"byteLength": len(buf), "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}]}
json.dump(gltf, open(sys.argv[1], "w"))
