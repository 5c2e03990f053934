#include "core/triangle_mesh.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "core/parallel.h"

namespace lodsmith {

TriangleMesh FlattenScene(const Scene& scene) { return FlattenPrimitives(scene.primitives); }

TriangleMesh FlattenPrimitives(const std::vector<Primitive>& primitives) {
  TriangleMesh m;
  size_t vertices = 0, indices = 0;
  for (const Primitive& p : primitives) vertices += p.positions.size(), indices += p.indices.size();
  m.positions.reserve(vertices);
  m.indices.reserve(indices);
  for (const Primitive& p : primitives) {
    const uint32_t base = uint32_t(m.positions.size());
    m.positions.insert(m.positions.end(), p.positions.begin(), p.positions.end());
    for (uint32_t i : p.indices) m.indices.push_back(base + i);
  }
  return m;
}

Primitive PrimitiveFromMesh(TriangleMesh mesh, std::string name) {
  Primitive p;
  p.name = std::move(name);
  p.positions = std::move(mesh.positions);
  p.indices = std::move(mesh.indices);
  return p;
}

Scene SceneFromMesh(TriangleMesh mesh) {
  Scene s;
  s.primitives.push_back(PrimitiveFromMesh(std::move(mesh), "mesh"));
  return s;
}

uint64_t HubFanWork(const std::vector<uint32_t>& ids, size_t vertex_count, uint32_t above) {
  std::vector<uint32_t> corners(vertex_count, 0);
  for (uint32_t i : ids)
    if (i < vertex_count) ++corners[i];
  uint64_t work = 0;
  for (uint32_t d : corners)
    if (d > above) work += uint64_t(d) * d;
  return work;
}

namespace {

// A triangle's corners with the smallest (by value, x then y then z) first and the other two in
// ascending order, which is the same for a triangle and its reversed copy; `flipped` says whether
// that order is the triangle's own cyclic order reversed. -0 reads as +0. False for a repeated
// index, an index out of range, a non-finite corner or two corners at one point.
bool CanonicalCorners(const Vec3* positions, size_t vertex_count, const uint32_t* t, std::array<float, 9>* out, bool* flipped) {
  if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) return false;
  Vec3 c[3];
  for (int k = 0; k < 3; ++k) {
    if (t[k] >= vertex_count) return false;
    for (int j = 0; j < 3; ++j) {
      const float x = positions[t[k]][j];
      if (!std::isfinite(x)) return false;
      c[k][j] = x + 0.0f;  // -0 -> +0
    }
  }
  if (c[0] == c[1] || c[1] == c[2] || c[0] == c[2]) return false;  // two corners at one point: no area
  int first = 0;
  for (int k = 1; k < 3; ++k)
    if (c[k] < c[first]) first = k;
  int second = (first + 1) % 3, third = (first + 2) % 3;
  *flipped = c[third] < c[second];
  if (*flipped) std::swap(second, third);
  const int order[3] = {first, second, third};
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 3; ++j) (*out)[3 * k + j] = c[order[k]][j];
  return true;
}

uint64_t HashCorners(const std::array<float, 9>& c) {
  uint64_t h = 0x9e3779b97f4a7c15ull;
  for (float f : c) {
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    h ^= bits;
    h *= 0xff51afd7ed558ccdull;
    h ^= h >> 32;
  }
  h ^= h >> 29;
  h *= 0xc4ceb9fe1a85ec53ull;
  return h ^ (h >> 32);
}

}  // namespace

FaceCopies FindFaceCopies(const Vec3* positions, size_t vertex_count, const uint32_t* indices, size_t index_count,
                          unsigned threads, const uint32_t* group) {
  const size_t nt = index_count / 3;
  if (nt < 2) return {};
  // Each triangle's hash (UINT64_MAX: degenerate or not finite, never a repeat).
  std::vector<uint64_t> hash(nt);
  ParallelFor(nt, threads, [&](size_t b, size_t e, unsigned) {
    std::array<float, 9> c;
    bool flipped;
    for (size_t t = b; t < e; ++t)
      hash[t] = CanonicalCorners(positions, vertex_count, indices + 3 * t, &c, &flipped)
                    ? (HashCorners(c) ^ (group ? (group[t] + 1) * 0x9e3779b97f4a7c15ull : 0)) >> 1
                    : UINT64_MAX;
  });
  // Buckets of about 1024 triangles by the hash's top bits (a stable counting sort), so each is
  // checked with a bitmap that stays in the L1 cache: 16 bits per triangle, one found set already
  // marks its bit as seen twice (a copy, or a collision of about one triangle in 16), and only
  // the triangles on such bits are compared exactly, ordered by (hash, group, corners, triangle):
  // a run of equal hash, group and corners is one face's copies, in triangle order, and each
  // after the first is a repeat when an earlier one has its winding, else a reversed copy.
  const int bucket_bits = std::clamp(int(std::ceil(std::log2(double(nt) / 1024))), 0, 20);
  const size_t buckets = size_t(1) << bucket_bits;
  auto bucket_of = [&](uint64_t h) { return bucket_bits ? size_t(h >> (63 - bucket_bits)) : size_t(0); };
  std::vector<uint32_t> start(buckets + 1, 0);
  for (uint64_t h : hash)
    if (h != UINT64_MAX) ++start[bucket_of(h) + 1];
  for (size_t k = 0; k < buckets; ++k) start[k + 1] += start[k];
  std::vector<uint32_t> order(start[buckets]);
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t t = 0; t < nt; ++t)
      if (hash[t] != UINT64_MAX) order[fill[bucket_of(hash[t])]++] = uint32_t(t);
  }
  struct Candidate {
    uint64_t hash;
    uint32_t group;
    std::array<float, 9> corners;
    uint32_t tri;
    bool flipped;
    bool operator<(const Candidate& o) const {
      if (hash != o.hash) return hash < o.hash;
      if (group != o.group) return group < o.group;
      if (corners != o.corners) return corners < o.corners;
      return tri < o.tri;
    }
    bool Same(const Candidate& o) const { return hash == o.hash && group == o.group && corners == o.corners; }
  };
  // Each copy as 2 x triangle + (1 for a reversed copy).
  std::vector<uint64_t> copies = GatherInOrder<uint64_t>(buckets, threads, [&](size_t k, std::vector<uint64_t>& out) {
    const uint32_t* first = order.data() + start[k];
    const size_t count = start[k + 1] - start[k];
    if (count < 2) return;
    const int bits = std::max(6, int(std::ceil(std::log2(double(count) * 16))));
    thread_local std::vector<uint64_t> seen, twice;
    seen.assign(size_t(1) << (bits - 6), 0);
    twice.assign(seen.size(), 0);
    const uint64_t mask = (uint64_t(1) << bits) - 1;
    for (size_t i = 0; i < count; ++i) {
      const uint64_t bit = hash[first[i]] & mask, m = uint64_t(1) << (bit & 63);
      twice[bit >> 6] |= seen[bit >> 6] & m;
      seen[bit >> 6] |= m;
    }
    thread_local std::vector<Candidate> candidates;
    candidates.clear();
    for (size_t i = 0; i < count; ++i) {
      const uint32_t t = first[i];
      const uint64_t bit = hash[t] & mask;
      if (!(twice[bit >> 6] >> (bit & 63) & 1)) continue;
      Candidate c{hash[t], group ? group[t] : 0, {}, t, false};
      CanonicalCorners(positions, vertex_count, indices + 3 * size_t(t), &c.corners, &c.flipped);
      candidates.push_back(c);
    }
    std::sort(candidates.begin(), candidates.end());
    bool wound[2] = {false, false};  // the windings met so far in the current run
    for (size_t i = 0; i < candidates.size(); ++i) {
      const Candidate& c = candidates[i];
      if (i == 0 || !c.Same(candidates[i - 1])) {
        wound[0] = wound[1] = false;
        wound[c.flipped] = true;
        continue;
      }
      out.push_back(2 * uint64_t(c.tri) + (wound[c.flipped] ? 0 : 1));
      wound[c.flipped] = true;
    }
  });
  std::sort(copies.begin(), copies.end());
  FaceCopies result;
  for (uint64_t c : copies) (c & 1 ? result.reversed : result.repeats).push_back(uint32_t(c >> 1));
  return result;
}

StrayVertices FindStrayVertices(const TriangleMesh& mesh, double min_spread) {
  StrayVertices out;
  std::vector<uint8_t> used(mesh.positions.size(), 0);
  for (uint32_t i : mesh.indices)
    if (i < used.size()) used[i] = 1;
  std::vector<uint32_t> ids;
  for (uint32_t v = 0; v < used.size(); ++v) {
    const Vec3& p = mesh.positions[v];
    if (used[v] && std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2])) ids.push_back(v);
  }
  const size_t n = ids.size();
  if (n < 8) return out;
  const size_t k = std::max<size_t>(3, n / 1000);  // a whole stray triangle is outside
  double lo[3], hi[3], all_lo[3], all_hi[3];
  std::vector<float> c(n);
  for (int a = 0; a < 3; ++a) {
    for (size_t i = 0; i < n; ++i) c[i] = mesh.positions[ids[i]][a];
    const auto [mn, mx] = std::minmax_element(c.begin(), c.end());
    all_lo[a] = *mn, all_hi[a] = *mx;
    std::nth_element(c.begin(), c.begin() + k, c.end());
    lo[a] = c[k];
    std::nth_element(c.begin(), c.begin() + (n - 1 - k), c.end());
    hi[a] = c[n - 1 - k];
  }
  auto diagonal = [](const double* a, const double* b) {
    return std::sqrt((b[0] - a[0]) * (b[0] - a[0]) + (b[1] - a[1]) * (b[1] - a[1]) + (b[2] - a[2]) * (b[2] - a[2]));
  };
  const double core = diagonal(lo, hi), whole = diagonal(all_lo, all_hi);
  if (!(core > 0) || !(whole >= min_spread * core)) return out;
  double farthest = -1;
  for (uint32_t v : ids) {
    const Vec3& p = mesh.positions[v];
    double outside = 0;  // distance outside the core box, per axis the larger side
    for (int a = 0; a < 3; ++a) outside = std::max({outside, lo[a] - p[a], p[a] - hi[a]});
    if (outside <= core) continue;
    ++out.count;
    if (outside > farthest) farthest = outside, out.farthest = p;
  }
  out.spread = whole / core;
  return out;
}

}  // namespace lodsmith
