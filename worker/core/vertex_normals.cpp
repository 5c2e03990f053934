#include "core/vertex_normals.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numeric>
#include <tuple>

namespace lodsmith {
namespace {

using D3 = std::array<double, 3>;

D3 Sub(const Vec3& a, const Vec3& b) { return {double(a[0]) - b[0], double(a[1]) - b[1], double(a[2]) - b[2]}; }
D3 Cross(const D3& a, const D3& b) { return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; }
double Dot(const D3& a, const D3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double Length(const D3& a) { return std::sqrt(Dot(a, a)); }

// The angle at corner a of triangle (a, b, c), 0 when an edge has no length.
double CornerAngle(const Vec3& a, const Vec3& b, const Vec3& c) {
  const D3 u = Sub(b, a), v = Sub(c, a);
  const double lu = Length(u), lv = Length(v);
  if (!(lu > 0) || !(lv > 0)) return 0;
  return std::acos(std::clamp(Dot(u, v) / (lu * lv), -1.0, 1.0));
}

uint32_t Find(std::vector<uint32_t>& parent, uint32_t x) {
  while (parent[x] != x) x = parent[x] = parent[parent[x]];
  return x;
}

void Union(std::vector<uint32_t>& parent, uint32_t a, uint32_t b) {
  a = Find(parent, a), b = Find(parent, b);
  if (a != b) parent[std::max(a, b)] = std::min(a, b);  // the lower corner is the root: deterministic
}

// Welded position ids: vertices at bit-equal positions (+0 and -0 alike) share one.
std::vector<uint32_t> WeldPositions(const std::vector<Vec3>& positions) {
  auto bits = [&](uint32_t v) {
    std::array<uint32_t, 3> b{};
    for (int k = 0; k < 3; ++k) {
      const float f = positions[v][k] == 0.0f ? 0.0f : positions[v][k];
      std::memcpy(&b[k], &f, 4);
    }
    return b;
  };
  std::vector<uint32_t> order(positions.size());
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return bits(a) < bits(b); });
  std::vector<uint32_t> id(positions.size());
  for (size_t i = 0; i < order.size(); ++i)
    id[order[i]] = i > 0 && bits(order[i]) == bits(order[i - 1]) ? id[order[i - 1]] : order[i];
  return id;
}

}  // namespace

Primitive WithVertexNormals(const Primitive& in, const VertexNormalOptions& options) {
  const size_t nv = in.positions.size(), nt = in.indices.size() / 3;
  const double cos_crease = std::cos(std::clamp(options.crease_angle_degrees, 0.0, 180.0) * M_PI / 180.0);
  const std::vector<uint32_t> weld = WeldPositions(in.positions);
  auto valid = [&](size_t t) {
    return in.indices[3 * t] < nv && in.indices[3 * t + 1] < nv && in.indices[3 * t + 2] < nv;
  };
  // Unit face normals; zero for degenerate (or out-of-range) triangles, which join no group.
  std::vector<D3> face(nt, D3{0, 0, 0});
  for (size_t t = 0; t < nt; ++t) {
    if (!valid(t)) continue;
    const Vec3 &a = in.positions[in.indices[3 * t]], &b = in.positions[in.indices[3 * t + 1]], &c = in.positions[in.indices[3 * t + 2]];
    const D3 n = Cross(Sub(b, a), Sub(c, a));
    const double len = Length(n);
    if (len > 0 && std::isfinite(len)) face[t] = {n[0] / len, n[1] / len, n[2] / len};
  }
  auto live = [&](size_t t) { return face[t][0] != 0 || face[t][1] != 0 || face[t][2] != 0; };
  // Edges by welded end points; an edge of exactly two live triangles within the crease angle
  // joins their corners at both end points.
  struct Side {
    uint32_t lo, hi, tri;
  };
  std::vector<Side> sides;
  sides.reserve(3 * nt);
  for (size_t t = 0; t < nt; ++t) {
    if (!live(t)) continue;
    for (int k = 0; k < 3; ++k) {
      const uint32_t a = weld[in.indices[3 * t + k]], b = weld[in.indices[3 * t + (k + 1) % 3]];
      if (a != b) sides.push_back({std::min(a, b), std::max(a, b), uint32_t(t)});
    }
  }
  std::sort(sides.begin(), sides.end(), [](const Side& x, const Side& y) { return std::tie(x.lo, x.hi, x.tri) < std::tie(y.lo, y.hi, y.tri); });
  std::vector<uint32_t> parent(3 * nt);
  std::iota(parent.begin(), parent.end(), 0u);
  auto corner_at = [&](uint32_t t, uint32_t w) {
    for (int k = 0; k < 3; ++k)
      if (weld[in.indices[3 * t + k]] == w) return 3 * t + k;
    return 3 * t;  // unreachable: the side came from this triangle
  };
  for (size_t i = 0; i < sides.size();) {
    size_t j = i;
    while (j < sides.size() && sides[j].lo == sides[i].lo && sides[j].hi == sides[i].hi) ++j;
    if (j - i == 2 && sides[i].tri != sides[i + 1].tri) {
      const uint32_t t1 = sides[i].tri, t2 = sides[i + 1].tri;
      if (Dot(face[t1], face[t2]) >= cos_crease)
        for (uint32_t w : {sides[i].lo, sides[i].hi}) Union(parent, corner_at(t1, w), corner_at(t2, w));
    }
    i = j;
  }
  // Group normals: angle-weighted sums of their triangles' normals.
  std::vector<D3> sum(3 * nt, D3{0, 0, 0});
  std::vector<D3> around(nv, D3{0, 0, 0});  // per welded position, for corners of degenerate triangles
  for (size_t t = 0; t < nt; ++t) {
    if (!live(t)) continue;
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = in.indices[3 * t + k];
      const double w = CornerAngle(in.positions[v], in.positions[in.indices[3 * t + (k + 1) % 3]], in.positions[in.indices[3 * t + (k + 2) % 3]]);
      D3& s = sum[Find(parent, uint32_t(3 * t + k))];
      D3& r = around[weld[v]];
      for (int c = 0; c < 3; ++c) s[c] += w * face[t][c], r[c] += w * face[t][c];
    }
  }
  auto unit = [](const D3& n, Vec3* out) {
    const double len = Length(n);
    if (!(len > 1e-30) || !std::isfinite(len)) return false;
    *out = {float(n[0] / len), float(n[1] / len), float(n[2] / len)};
    return true;
  };
  // New vertices: one per (vertex, group), numbered in order of first use.
  Primitive out;
  out.name = in.name;
  out.material = in.material;
  out.skin = in.skin;
  out.morph_set = in.morph_set;
  out.targets.resize(in.targets.size());
  std::vector<uint32_t> source;   // new vertex -> old
  std::vector<uint32_t> root_of;  // new vertex -> its group root (or UINT32_MAX)
  std::vector<std::pair<uint64_t, uint32_t>> keys(in.indices.size());  // ((vertex, group root), corner)
  for (size_t c = 0; c < in.indices.size(); ++c) {
    const size_t t = c / 3;
    const uint32_t v = in.indices[c];
    const uint32_t root = t < nt && live(t) ? Find(parent, uint32_t(c)) : UINT32_MAX;
    keys[c] = {(uint64_t(v) << 32) | root, uint32_t(c)};
  }
  std::vector<std::pair<uint64_t, uint32_t>> sorted = keys;
  std::sort(sorted.begin(), sorted.end());
  // First corner of each key, so numbering follows first use in triangle order.
  std::vector<uint32_t> first_of(in.indices.size());
  for (size_t i = 0; i < sorted.size(); ++i)
    first_of[sorted[i].second] = i > 0 && sorted[i].first == sorted[i - 1].first ? first_of[sorted[i - 1].second] : sorted[i].second;
  std::vector<uint32_t> new_index(in.indices.size(), UINT32_MAX);
  out.indices.resize(in.indices.size());
  for (size_t c = 0; c < in.indices.size(); ++c) {
    const uint32_t f = first_of[c];
    if (new_index[f] == UINT32_MAX) {
      new_index[f] = uint32_t(source.size());
      source.push_back(in.indices[c]);
      root_of.push_back(uint32_t(keys[c].first & 0xffffffffu));
    }
    out.indices[c] = new_index[f];
  }
  // A vertex no triangle uses keeps its place at the end (with its position's normal).
  std::vector<bool> used(nv, false);
  for (uint32_t v : in.indices)
    if (v < nv) used[v] = true;
  for (uint32_t v = 0; v < nv; ++v)
    if (!used[v]) source.push_back(v), root_of.push_back(UINT32_MAX);
  auto copy = [&](const auto& from, auto& to) {
    if (from.size() != nv) return;
    to.resize(source.size());
    for (size_t i = 0; i < source.size(); ++i) to[i] = from[source[i]];
  };
  // Out-of-range corners (the importer refuses those; kept here rather than read past the end).
  for (size_t i = 0; i < source.size(); ++i)
    if (source[i] >= nv) source[i] = 0;
  if (nv == 0) {
    out.indices.clear();
    return out;
  }
  copy(in.positions, out.positions);
  copy(in.uv0, out.uv0);
  copy(in.uv1, out.uv1);
  copy(in.colors, out.colors);
  copy(in.joints, out.joints);
  copy(in.weights, out.weights);
  for (size_t k = 0; k < in.targets.size(); ++k) {
    copy(in.targets[k].positions, out.targets[k].positions);
    copy(in.targets[k].normals, out.targets[k].normals);
  }
  out.normals.resize(source.size());
  for (size_t i = 0; i < source.size(); ++i) {
    Vec3 n{0, 0, 1};
    if (!(root_of[i] != UINT32_MAX && unit(sum[root_of[i]], &n))) unit(around[weld[source[i]]], &n);
    out.normals[i] = n;
  }
  return out;
}

}  // namespace lodsmith
