// Helpers shared by the tests: paths to test data and tiny hand-built meshes.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/scene.h"
#include "core/triangle_mesh.h"

namespace lodsmith::test {

// The JSON chunk of a GLB (its length at byte 12, the text from byte 20).
inline nlohmann::json GlbJson(const std::vector<uint8_t>& glb) {
  uint32_t n = 0;
  std::memcpy(&n, glb.data() + 12, 4);
  return nlohmann::json::parse(std::string(reinterpret_cast<const char*>(glb.data()) + 20, n));
}

inline std::string Assimp(const std::string& rel) { return std::string(LODSMITH_ASSIMP_MODELS) + "/" + rel; }
inline std::string Data(const std::string& rel) { return std::string(LODSMITH_TEST_DATA) + "/" + rel; }

// A fresh empty folder under the system temp dir, unique per test.
inline std::filesystem::path TempDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  auto dir = std::filesystem::temp_directory_path() / ("lodsmith-test-" + std::string(info->test_suite_name()) + "-" +
                                                      info->name() + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// Axis-aligned box [lo, hi]^3 as 12 outward-facing triangles on 8 shared vertices.
inline Primitive BoxPrimitive(Vec3 lo, Vec3 hi) {
  Primitive p;
  for (int i = 0; i < 8; ++i) p.positions.push_back({i & 1 ? hi[0] : lo[0], i & 2 ? hi[1] : lo[1], i & 4 ? hi[2] : lo[2]});
  p.indices = {0, 2, 1, 1, 2, 3,  4, 5, 6, 5, 7, 6,  0, 1, 4, 1, 5, 4,
               2, 6, 3, 3, 6, 7,  0, 4, 2, 2, 4, 6,  1, 3, 5, 3, 7, 5};
  return p;
}

// n x n quads (2 n^2 triangles) on the unit square at z = 0, facing +z.
inline Primitive FlatGrid(int n) {
  Primitive p;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) p.positions.push_back({float(i) / n, float(j) / n, 0});
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const uint32_t a = j * (n + 1) + i, b = a + 1, c = a + n + 1, d = c + 1;
      p.indices.insert(p.indices.end(), {a, b, d, a, d, c});
    }
  return p;
}

// A normal-mapped sheet whose UVs are mirrored at x = 0.5, as artists mirror a symmetric model's
// texture: n x n quads on the unit square facing +z, u = |x - 0.5|, v = y. The right half's
// tangent is +x with w = +1, the left half's -x with w = -1 (bitangent cross(n, t) * w = +y on
// both); the seam's vertices are duplicated, the same position, UV and normal on both sides, only
// the tangents differ. n even.
inline Primitive MirroredTangentSheet(int n) {
  Primitive p;
  const int h = n / 2;
  for (int side = 0; side < 2; ++side) {  // 0: left, 1: right
    const uint32_t base = uint32_t(p.positions.size());
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= h; ++i) {
        const float x = float(side * h + i) / n, y = float(j) / n;
        p.positions.push_back({x, y, 0});
        p.normals.push_back({0, 0, 1});
        p.uv0.push_back({std::fabs(x - 0.5f), y});
        p.tangents.push_back(side ? Vec4{1, 0, 0, 1} : Vec4{-1, 0, 0, -1});
      }
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < h; ++i) {
        const uint32_t a = base + j * (h + 1) + i, b = a + 1, c = a + h + 1, d = c + 1;
        p.indices.insert(p.indices.end(), {a, b, d, a, d, c});
      }
  }
  return p;
}

// Two cones base to base, apexes at z = +-1 and the rim (radius 1) at z = 0 in `slices` segments:
// closed, convex around the origin, each apex in `slices` triangles (a hub past a thousand).
inline Primitive Bicone(int slices) {
  Primitive p;
  p.positions.push_back({0, 0, 1});
  p.positions.push_back({0, 0, -1});
  for (int i = 0; i < slices; ++i) {
    const double a = 2 * M_PI * i / slices;
    p.positions.push_back({float(std::cos(a)), float(std::sin(a)), 0});
  }
  for (int i = 0; i < slices; ++i) {
    const uint32_t r0 = 2 + uint32_t(i), r1 = 2 + uint32_t((i + 1) % slices);
    p.indices.insert(p.indices.end(), {0, r0, r1, 1, r1, r0});
  }
  return p;
}

inline Scene SceneOf(Primitive p) {
  Scene s;
  s.primitives.push_back(std::move(p));
  return s;
}

}  // namespace lodsmith::test

namespace lodsmith::test {

// Closed UV sphere (poles shared), outward winding.
inline TriangleMesh Sphere(Vec3 c, float r, int stacks = 48, int slices = 96) {
  TriangleMesh m;
  m.positions.push_back({c[0], c[1], c[2] + r});
  for (int i = 1; i < stacks; ++i) {
    const double th = M_PI * i / stacks;
    for (int j = 0; j < slices; ++j) {
      const double ph = 2 * M_PI * j / slices;
      m.positions.push_back({float(c[0] + r * std::sin(th) * std::cos(ph)), float(c[1] + r * std::sin(th) * std::sin(ph)),
                             float(c[2] + r * std::cos(th))});
    }
  }
  m.positions.push_back({c[0], c[1], c[2] - r});
  const uint32_t south = uint32_t(m.positions.size() - 1);
  auto ring = [&](int i, int j) { return uint32_t(1 + (i - 1) * slices + (j % slices)); };
  for (int j = 0; j < slices; ++j) m.indices.insert(m.indices.end(), {0, ring(1, j), ring(1, j + 1)});
  for (int i = 1; i + 1 < stacks; ++i)
    for (int j = 0; j < slices; ++j) {
      m.indices.insert(m.indices.end(), {ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)});
      m.indices.insert(m.indices.end(), {ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)});
    }
  for (int j = 0; j < slices; ++j) m.indices.insert(m.indices.end(), {south, ring(stacks - 1, j + 1), ring(stacks - 1, j)});
  return m;
}

// Closed torus around the z axis, outward winding.
inline TriangleMesh Torus(float R, float r, int nu = 96, int nv = 48) {
  TriangleMesh m;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * M_PI * i / nu, v = 2 * M_PI * j / nv;
      m.positions.push_back({float((R + r * std::cos(v)) * std::cos(u)), float((R + r * std::cos(v)) * std::sin(u)),
                             float(r * std::sin(v))});
    }
  auto id = [&](int i, int j) { return uint32_t((i % nu) * nv + (j % nv)); };
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      m.indices.insert(m.indices.end(), {id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.indices.insert(m.indices.end(), {id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return m;
}

inline TriangleMesh BoxMesh(Vec3 lo, Vec3 hi) {
  Primitive p = BoxPrimitive(lo, hi);
  return TriangleMesh{p.positions, p.indices};
}

// The unit cube as six separate faces (4 vertices each, outward winding); `per_vertex(p, face, i, j)`
// adds the attributes of the vertex at corner (i, j) of face `face` (axis = face / 2, side = face % 2).
template <typename PerVertex>
Primitive FacetedCube(PerVertex per_vertex) {
  Primitive p;
  for (int face = 0; face < 6; ++face) {
    const int axis = face / 2, side = face % 2, ua = (axis + 1) % 3, va = (axis + 2) % 3;
    const uint32_t base = uint32_t(p.positions.size());
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 2; ++i) {
        Vec3 q{};
        q[axis] = float(side), q[ua] = float(i), q[va] = float(j);
        p.positions.push_back(q);
        per_vertex(p, face, i, j);
      }
    if (side) p.indices.insert(p.indices.end(), {base, base + 1, base + 3, base, base + 3, base + 2});
    else p.indices.insert(p.indices.end(), {base, base + 3, base + 1, base, base + 2, base + 3});
  }
  return p;
}

// A skinned arm: a closed tube of radius 0.1 along y from 0 to 2 (`rings` x `slices`, capped),
// bound to two joints: "shoulder" at the origin and its child "elbow" at y = 1. The elbow's
// weight rises smoothly from 0 to 1 over y in [0.85, 1.15]; elsewhere one joint has it all.
inline Scene SkinnedArm(int rings = 101, int slices = 32) {
  Scene s;
  Node shoulder, elbow;
  shoulder.name = "shoulder";
  elbow.name = "elbow";
  elbow.parent = 0;
  elbow.translation = {0, 1, 0};
  s.nodes = {shoulder, elbow};
  Skin skin;
  skin.name = "arm";
  skin.joints = {0, 1};
  std::array<float, 16> id = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}, down = id;
  down[13] = -1;  // the inverse of the elbow's bind transform (a translation by y = 1)
  skin.inverse_bind = {id, down};
  s.skins = {skin};
  Primitive p;
  p.name = "arm";
  p.skin = 0;
  auto add = [&](float x, float y, float z) {
    p.positions.push_back({x, y, z});
    const double t = std::clamp((y - 0.85) / 0.3, 0.0, 1.0), w = t * t * (3 - 2 * t);
    if (w <= 0) p.joints.push_back({0, 0, 0, 0}), p.weights.push_back({1, 0, 0, 0});
    else if (w >= 1) p.joints.push_back({1, 0, 0, 0}), p.weights.push_back({1, 0, 0, 0});
    else p.joints.push_back({0, 1, 0, 0}), p.weights.push_back({float(1 - w), float(w), 0, 0});
  };
  for (int r = 0; r < rings; ++r)
    for (int k = 0; k < slices; ++k) {
      const double a = 2 * M_PI * k / slices;
      add(float(0.1 * std::cos(a)), float(2.0 * r / (rings - 1)), float(0.1 * std::sin(a)));
    }
  const uint32_t bottom = uint32_t(p.positions.size());
  add(0, 0, 0);
  add(0, 2, 0);
  const uint32_t S = uint32_t(slices);
  for (uint32_t r = 0; r + 1 < uint32_t(rings); ++r)
    for (uint32_t k = 0; k < S; ++k) {
      const uint32_t a = r * S + k, b = r * S + (k + 1) % S, c = a + S, d = b + S;
      p.indices.insert(p.indices.end(), {a, c, b, b, c, d});
    }
  for (uint32_t k = 0; k < S; ++k) {
    p.indices.insert(p.indices.end(), {bottom, k, (k + 1) % S});
    const uint32_t top = (uint32_t(rings) - 1) * S;
    p.indices.insert(p.indices.end(), {bottom + 1, top + (k + 1) % S, top + k});
  }
  s.primitives.push_back(std::move(p));
  return s;
}

// The scene's skinned primitives posed with node `node` rotated by quaternion `q` (x, y, z, w;
// that node keeps its translation and scale, and a matrix it has is replaced by them and `q`),
// linear blend skinning with the scene's nodes and skins; static primitives as they are.
inline TriangleMesh Posed(const Scene& s, int node, std::array<double, 4> q) {
  using M = std::array<double, 16>;  // column-major
  auto mul = [](const M& a, const M& b) {
    M r{};
    for (int c = 0; c < 4; ++c)
      for (int rr = 0; rr < 4; ++rr)
        for (int k = 0; k < 4; ++k) r[c * 4 + rr] += a[k * 4 + rr] * b[c * 4 + k];
    return r;
  };
  std::vector<M> world(s.nodes.size());
  for (size_t i = 0; i < s.nodes.size(); ++i) {
    const Node& n = s.nodes[i];
    const auto [x, y, z, w] = int(i) == node ? q : n.rotation;
    M local = {1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w), 0,
               2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w), 0,
               2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y), 0,
               n.translation[0], n.translation[1], n.translation[2], 1};
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < 3; ++r) local[c * 4 + r] *= n.scale[c];
    if (n.has_matrix && int(i) != node) local = n.matrix;
    world[i] = n.parent >= 0 ? mul(world[size_t(n.parent)], local) : local;
  }
  TriangleMesh out;
  for (const Primitive& p : s.primitives) {
    const uint32_t base = uint32_t(out.positions.size());
    for (size_t v = 0; v < p.positions.size(); ++v) {
      Vec3 at = p.positions[v];
      if (p.skin >= 0) {
        const Skin& sk = s.skins[size_t(p.skin)];
        double acc[3] = {0, 0, 0};
        for (int k = 0; k < 4; ++k) {
          if (p.weights[v][k] <= 0) continue;
          const size_t j = p.joints[v][k];
          M ibm;
          for (int e = 0; e < 16; ++e) ibm[e] = sk.inverse_bind[j][e];
          const M m = mul(world[size_t(sk.joints[j])], ibm);
          for (int r = 0; r < 3; ++r)
            acc[r] += p.weights[v][k] * (m[r] * at[0] + m[4 + r] * at[1] + m[8 + r] * at[2] + m[12 + r]);
        }
        at = {float(acc[0]), float(acc[1]), float(acc[2])};
      }
      out.positions.push_back(at);
    }
    for (uint32_t i : p.indices) out.indices.push_back(base + i);
  }
  return out;
}

}  // namespace lodsmith::test
