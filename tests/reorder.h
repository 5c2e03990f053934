// The same mesh in another order (for the simplifier's order-independence tests and benchmark):
// no gtest, so the benchmarks can use it too.
#pragma once

#include <cstdint>
#include <vector>

#include "core/scene.h"

namespace lodsmith::test {

inline std::vector<uint32_t> Iota(size_t n) {
  std::vector<uint32_t> v(n);
  for (uint32_t i = 0; i < n; ++i) v[i] = i;
  return v;
}

// Iota(n) in a random order (Fisher-Yates on a 64-bit LCG: the same on every platform).
inline std::vector<uint32_t> Shuffled(size_t n, uint64_t seed) {
  std::vector<uint32_t> order = Iota(n);
  for (size_t i = n; i-- > 1;) {
    seed = seed * 6364136223846793005ull + 1442695040888963407ull;
    std::swap(order[i], order[(seed >> 33) % (i + 1)]);
  }
  return order;
}

// p's positions (and UVs) with vertex i of the result = vertex vertices[i] of p, and triangle t
// of the result = triangle tris[t] of p.
inline Primitive Renumbered(const Primitive& p, const std::vector<uint32_t>& vertices, const std::vector<uint32_t>& tris) {
  Primitive q;
  std::vector<uint32_t> where(vertices.size());
  for (uint32_t i = 0; i < vertices.size(); ++i) {
    where[vertices[i]] = i;
    q.positions.push_back(p.positions[vertices[i]]);
    if (!p.uv0.empty()) q.uv0.push_back(p.uv0[vertices[i]]);
  }
  for (uint32_t t : tris)
    for (int c = 0; c < 3; ++c) q.indices.push_back(where[p.indices[3 * t + c]]);
  return q;
}

}  // namespace lodsmith::test
