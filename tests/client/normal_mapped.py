#!/usr/bin/env python3
"""Writes a normal-mapped glTF test asset with tangents and mirrored UVs, as artists lay out a
symmetric model: a UV sphere (radius 1, 24 x 48) in two halves with their own vertices, u running
away from the mirror line on both (u = |a - pi| / pi), v = latitude. TANGENT is the direction of
increasing u (perpendicular to the normal), w the bitangent's sign: +1 on one half, -1 on the
mirrored one. The normal map is a 2 x 2 flat PNG in a data URI.
Usage: normal_mapped.py OUT.gltf"""
import base64, json, math, struct, sys, zlib

stacks, slices = 24, 48
pos, nrm, uv, tan, idx = [], [], [], [], []
for half in (0, 1):
    base = len(pos)
    cols = slices // 2
    for i in range(stacks + 1):
        t = math.pi * i / stacks
        for k in range(cols + 1):
            a = 2 * math.pi * (half * cols + k) / slices
            p = (math.sin(t) * math.cos(a), math.cos(t), math.sin(t) * math.sin(a))
            p = tuple(0.0 if abs(c) < 1e-12 else c for c in p)  # the poles and a = 2 pi weld exactly
            pos.append(p)
            nrm.append(p)
            u = abs(a - math.pi) / math.pi
            uv.append((u, i / stacks))
            east = (-math.sin(a), 0.0, math.cos(a))  # d p / d a, normalized
            du = 1.0 if half == 1 else -1.0          # u grows with a on the second half only
            tx = tuple(du * c for c in east)
            # w: the sign that makes cross(n, t) * w the direction of increasing v (d p / d t)
            dt = (math.cos(t) * math.cos(a), -math.sin(t), math.cos(t) * math.sin(a))
            c = (p[1] * tx[2] - p[2] * tx[1], p[2] * tx[0] - p[0] * tx[2], p[0] * tx[1] - p[1] * tx[0])
            w = 1.0 if sum(c[j] * dt[j] for j in range(3)) >= 0 else -1.0
            tan.append(tx + (w,))
    for i in range(stacks):
        for k in range(cols):
            a, b = base + i * (cols + 1) + k, base + i * (cols + 1) + k + 1
            c, d = a + cols + 1, b + cols + 1
            if i != 0: idx += [a, b, c]
            if i != stacks - 1: idx += [b, d, c]
# Outward winding: (b - a) x (c - a) . a > 0 for the first triangle off the pole, else flip all.
def sub(x, y): return tuple(x[j] - y[j] for j in range(3))
def cross(x, y): return (x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0])
A, B, C = (pos[j] for j in idx[:3])
if sum(m * n for m, n in zip(cross(sub(B, A), sub(C, A)), A)) < 0:
    for j in range(0, len(idx), 3): idx[j + 1], idx[j + 2] = idx[j + 2], idx[j + 1]

def png(w, h, rgb):
    raw = b"".join(b"\0" + bytes(rgb) * w for _ in range(h))
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xffffffff)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) + \
        chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")

blobs = [b"".join(struct.pack("<3f", *v) for v in pos), b"".join(struct.pack("<3f", *v) for v in nrm),
         b"".join(struct.pack("<2f", *v) for v in uv), b"".join(struct.pack("<4f", *v) for v in tan),
         struct.pack("<%dH" % len(idx), *idx)]
buf, views = b"", []
for j, b in enumerate(blobs):
    views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": len(b), "target": 34963 if j == 4 else 34962})
    buf += b + b"\0" * (-len(b) % 4)
n = len(pos)
accessors = [
    {"bufferView": 0, "componentType": 5126, "count": n, "type": "VEC3",
     "min": [min(p[j] for p in pos) for j in range(3)], "max": [max(p[j] for p in pos) for j in range(3)]},
    {"bufferView": 1, "componentType": 5126, "count": n, "type": "VEC3"},
    {"bufferView": 2, "componentType": 5126, "count": n, "type": "VEC2"},
    {"bufferView": 3, "componentType": 5126, "count": n, "type": "VEC4"},
    {"bufferView": 4, "componentType": 5123, "count": len(idx), "type": "SCALAR"},
]
gltf = {
    "asset": {"version": "2.0", "generator": "lodsmith tests/client/normal_mapped.py"},
    "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0, "name": "ball"}],
    "meshes": [{"name": "ball", "primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2, "TANGENT": 3},
                                               "indices": 4, "material": 0}]}],
    "materials": [{"name": "bumpy", "normalTexture": {"index": 0}, "pbrMetallicRoughness": {"metallicFactor": 0}}],
    "textures": [{"source": 0}],
    "images": [{"uri": "data:image/png;base64," + base64.b64encode(png(2, 2, (128, 128, 255))).decode()}],
    "accessors": accessors, "bufferViews": views,
    "buffers": [{"byteLength": len(buf), "uri": "data:application/octet-stream;base64," + base64.b64encode(buf).decode()}],
}
with open(sys.argv[1], "w") as f:
    json.dump(gltf, f)
