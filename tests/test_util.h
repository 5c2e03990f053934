// Helpers shared by the tests: paths to test data and tiny hand-built meshes.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "core/scene.h"
#include "core/triangle_mesh.h"

namespace lodsmith::test {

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

}  // namespace lodsmith::test
