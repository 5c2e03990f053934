#include "skin/skin_transfer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>
#include <unordered_map>

#include "core/parallel.h"
#include "core/triangle_grid.h"

namespace lodsmith {
namespace {

struct PositionKey {
  uint32_t bits[3];
  bool operator==(const PositionKey& o) const { return std::memcmp(bits, o.bits, sizeof bits) == 0; }
};
struct PositionHash {
  size_t operator()(const PositionKey& k) const {
    uint64_t h = 1469598103934665603ull;
    for (uint32_t b : k.bits) h = (h ^ b) * 1099511628211ull;
    return size_t(h);
  }
};
// Triangle (a, b, c)'s winding normal (b - a) x (c - a), 2 x area long.
std::array<double, 3> WindingNormal(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double u[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
  const double w[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
  return {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
}

// Per vertex, the sum of its triangles' winding normals (length 2 x area each): which way the
// surface there faces, from the geometry alone (files' normals can be smoothed across sheets).
std::vector<Vec3> FacingNormals(const std::vector<Vec3>& positions, const std::vector<uint32_t>& indices) {
  std::vector<Vec3> out(positions.size(), Vec3{0, 0, 0});
  for (size_t t = 0; t + 2 < indices.size(); t += 3) {
    const uint32_t i[3] = {indices[t], indices[t + 1], indices[t + 2]};
    if (i[0] >= positions.size() || i[1] >= positions.size() || i[2] >= positions.size()) continue;
    const std::array<double, 3> f = WindingNormal(positions[i[0]], positions[i[1]], positions[i[2]]);
    for (uint32_t v : i)
      for (int k = 0; k < 3; ++k) out[v][k] += float(f[k]);
  }
  return out;
}

PositionKey KeyOf(const Vec3& v) {
  Vec3 c = v;
  for (float& x : c) x = x == 0 ? 0.0f : x;  // -0 and +0 are one position
  PositionKey k;
  std::memcpy(k.bits, c.data(), sizeof k.bits);
  return k;
}

}  // namespace

// Some original primitives' triangles (skinned ones of one skin, or morphed ones of one morph
// set): a nearest-point grid over them and each vertex's influences and target deltas.
struct SkinTransfer::Source {
  TriangleMesh mesh;
  std::vector<Joints> joints;  // empty when the primitives are not skinned
  std::vector<Vec4> weights;
  std::vector<MorphTarget> targets;  // per target, the primitives' deltas concatenated (normals: all or none)
  std::unordered_map<PositionKey, uint32_t, PositionHash> exact;  // position -> its first vertex
  std::vector<uint32_t> same_next;  // the next vertex at the same position, UINT32_MAX = none
  std::vector<Vec3> facing;         // per vertex, its triangles' area-weighted winding normal
  std::unique_ptr<TriangleGrid> grid;
  double diagonal = 0;

  // Where a LOD vertex reads its values: an original vertex at its position, else the corners
  // of the nearest original triangle with their barycentric weights.
  struct Location {
    uint32_t vertex = UINT32_MAX;
    uint32_t corners[3] = {0, 0, 0};
    double bary[3] = {0, 0, 0};
    bool found = false;
  };

  Source(const Scene& original, const std::vector<int>& primitives) {
    bool skinned = true, morphed = true, morph_normals = true;
    for (int pi : primitives) {
      const Primitive& p = original.primitives[size_t(pi)];
      skinned = skinned && p.skin >= 0;
      morphed = morphed && p.morph_set >= 0 && p.targets.size() == original.primitives[size_t(primitives[0])].targets.size();
      for (const MorphTarget& t : p.targets) morph_normals = morph_normals && !t.normals.empty();
    }
    if (morphed && !primitives.empty()) targets.resize(original.primitives[size_t(primitives[0])].targets.size());
    for (int pi : primitives) {
      const Primitive& p = original.primitives[size_t(pi)];
      const uint32_t base = uint32_t(mesh.positions.size());
      mesh.positions.insert(mesh.positions.end(), p.positions.begin(), p.positions.end());
      if (skinned) {
        joints.insert(joints.end(), p.joints.begin(), p.joints.end());
        weights.insert(weights.end(), p.weights.begin(), p.weights.end());
      }
      for (size_t t = 0; t < targets.size(); ++t) {
        targets[t].positions.insert(targets[t].positions.end(), p.targets[t].positions.begin(), p.targets[t].positions.end());
        if (morph_normals) targets[t].normals.insert(targets[t].normals.end(), p.targets[t].normals.begin(), p.targets[t].normals.end());
      }
      for (uint32_t i : p.indices) mesh.indices.push_back(base + i);
    }
    const size_t nv = mesh.positions.size();
    same_next.assign(nv, UINT32_MAX);
    std::unordered_map<PositionKey, uint32_t, PositionHash> last;
    for (uint32_t v = 0; v < nv; ++v) {
      const PositionKey k = KeyOf(mesh.positions[v]);
      if (auto [it, fresh] = exact.emplace(k, v); !fresh) same_next[last[k]] = v;
      last[k] = v;
    }
    facing = FacingNormals(mesh.positions, mesh.indices);
    const Box b = BoundsOf(mesh.positions);
    diagonal = b.empty() ? 0 : b.diagonal();
    grid = std::make_unique<TriangleGrid>(mesh);
  }

  // `n`: the LOD vertex's facing normal (zero when unknown). Sheets that coincide but face apart
  // (closed lips, whose "open" target moves them apart and whose jaw weights differ) are told
  // apart by it: of the original vertices at the position, the one facing most like it; of the
  // nearest triangles, one that faces its way when the nearest does not (within twice its
  // distance and a hair).
  Location Locate(const Vec3& at, const Vec3& n) const {
    Location l;
    const bool has_n = n[0] != 0 || n[1] != 0 || n[2] != 0;
    if (auto it = exact.find(KeyOf(at)); it != exact.end()) {
      l.vertex = it->second;
      l.found = true;
      double best = -HUGE_VAL;
      if (has_n && same_next[l.vertex] != UINT32_MAX)
        for (uint32_t v = it->second; v != UINT32_MAX; v = same_next[v]) {
          const double d = double(facing[v][0]) * n[0] + double(facing[v][1]) * n[1] + double(facing[v][2]) * n[2];
          if (d > best) best = d, l.vertex = v;
        }
      return l;
    }
    const P3 p = {at[0], at[1], at[2]};
    TriangleGrid::Hit hit = grid->Nearest(p);
    if (hit.triangle == UINT32_MAX) return l;
    if (has_n) {
      const uint32_t* t = &mesh.indices[3 * size_t(hit.triangle)];
      const std::array<double, 3> f = WindingNormal(mesh.positions[t[0]], mesh.positions[t[1]], mesh.positions[t[2]]);
      if (f[0] * n[0] + f[1] * n[1] + f[2] * n[2] < 0) {
        const double reach = 2 * std::sqrt(hit.distance2) + 1e-6 * diagonal;
        const TriangleGrid::Hit alt = grid->NearestFacing(p, {n[0], n[1], n[2]}, reach * reach);
        if (alt.triangle != UINT32_MAX) hit = alt;
      }
    }
    for (int c = 0; c < 3; ++c) l.corners[c] = mesh.indices[3 * size_t(hit.triangle) + c], l.bary[c] = hit.bary[c];
    l.found = true;
    return l;
  }

  // The four influences at `l`: an original vertex's, else the corners' weights summed per
  // joint, the four largest kept and normalized.
  void Influences(const Location& l, Joints& j, Vec4& w) const {
    if (l.vertex != UINT32_MAX) {
      j = joints[l.vertex];
      w = weights[l.vertex];
      return;
    }
    std::array<std::pair<double, uint16_t>, 12> sum{};
    size_t n = 0;
    if (l.found)
      for (int c = 0; c < 3; ++c) {
        const uint32_t v = l.corners[c];
        for (int k = 0; k < 4; ++k) {
          const double x = l.bary[c] * weights[v][k];
          if (!(x > 0)) continue;
          size_t i = 0;
          while (i < n && sum[i].second != joints[v][k]) ++i;
          if (i == n) sum[n++] = {0.0, joints[v][k]};
          sum[i].first += x;
        }
      }
    // Largest first, ties to the lower joint: the same four whatever the corners' order.
    std::sort(sum.begin(), sum.begin() + n, [](const auto& a, const auto& b) {
      return a.first != b.first ? a.first > b.first : a.second < b.second;
    });
    double total = 0;
    for (size_t k = 0; k < std::min<size_t>(n, 4); ++k) total += sum[k].first;
    j = {0, 0, 0, 0};
    w = {0, 0, 0, 0};
    if (!(total > 0)) {  // no weight reaches the point (cannot happen with normalized input)
      w[0] = 1;
      return;
    }
    for (size_t k = 0; k < std::min<size_t>(n, 4); ++k) {
      j[k] = sum[k].second;
      w[k] = float(sum[k].first / total);
    }
  }

  // A target's delta at `l` (an original vertex's, else the corners' blended): exact for the
  // point of the original surface, since the original's morph is linear across each triangle.
  static Vec3 Delta(const std::vector<Vec3>& deltas, const Location& l) {
    if (l.vertex != UINT32_MAX) return deltas[l.vertex];
    if (!l.found) return {0, 0, 0};
    Vec3 d = {0, 0, 0};
    for (int k = 0; k < 3; ++k)
      d[k] = float(l.bary[0] * deltas[l.corners[0]][k] + l.bary[1] * deltas[l.corners[1]][k] + l.bary[2] * deltas[l.corners[2]][k]);
    return d;
  }
};

SkinTransfer::SkinTransfer(const Scene& original)
    : original_(original), once_(new std::once_flag[original.primitives.size() + 2]), sources_(original.primitives.size() + 2) {
  bool one_skin = true, one_set = true;
  for (size_t i = 0; i < original.primitives.size(); ++i) {
    const Primitive& p = original.primitives[i];
    if (p.skin >= 0) {
      all_.push_back(int(i));
      if (only_skin_ >= 0 && p.skin != only_skin_) one_skin = false;
      only_skin_ = p.skin;
    }
    if (p.morph_set >= 0) {
      morph_all_.push_back(int(i));
      if (only_morph_set_ >= 0 && p.morph_set != only_morph_set_) one_set = false;
      only_morph_set_ = p.morph_set;
    }
  }
  if (!one_skin) all_.clear(), only_skin_ = -1;
  if (!one_set) morph_all_.clear(), only_morph_set_ = -1;
}

SkinTransfer::~SkinTransfer() = default;

const SkinTransfer::Source& SkinTransfer::SourceOf(size_t slot) const {
  std::call_once(once_[slot], [&] {
    const size_t n = original_.primitives.size();
    sources_[slot] = std::make_unique<Source>(original_, slot < n ? std::vector<int>{int(slot)} : slot == n ? all_ : morph_all_);
  });
  return *sources_[slot];
}

void SkinTransfer::Apply(Scene& lod, const std::vector<int>& source, const SkinTransferOptions& options,
                         SkinTransferStats* stats) const {
  SkinTransferStats local;
  SkinTransferStats& st = stats ? *stats : local;
  st = {};
  for (Primitive& p : lod.primitives) {
    p.skin = -1;
    p.joints.clear();
    p.weights.clear();
    p.morph_set = -1;
    p.targets.clear();
  }
  lod.morph_sets.clear();
  const bool skins = !original_.skins.empty(), morphs = options.morphs && !original_.morph_sets.empty();
  if (!skins && !morphs) return;
  if (options.skeleton) {
    if (skins) lod.nodes = original_.nodes, lod.skins = original_.skins;
    lod.animations = original_.animations;  // the joints' tracks, and the morph weights' (exported where a set is used)
  }
  if (morphs) lod.morph_sets = original_.morph_sets;
  const unsigned threads = ResolveThreads(options.threads);
  const size_t n = original_.primitives.size();
  for (size_t li = 0; li < lod.primitives.size(); ++li) {
    Primitive& p = lod.primitives[li];
    const int src = li < source.size() ? source[li] : -1;
    size_t skin_slot = SIZE_MAX, morph_slot = SIZE_MAX;
    int skin = -1, morph_set = -1;
    if (src >= 0 && size_t(src) < n) {
      const Primitive& o = original_.primitives[size_t(src)];
      if (o.skin >= 0 && skins) skin_slot = size_t(src), skin = o.skin;
      if (o.morph_set >= 0 && morphs) morph_slot = size_t(src), morph_set = o.morph_set;
    } else {  // without a source: every skinned (morphed) primitive, when they share one skin (set)
      if (!all_.empty() && skins) skin_slot = n, skin = only_skin_;
      if (!morph_all_.empty() && morphs) morph_slot = n + 1, morph_set = only_morph_set_;
    }
    if (p.positions.empty()) skin_slot = morph_slot = SIZE_MAX;
    if (skin_slot == SIZE_MAX) ++st.static_primitives;
    if (skin_slot == SIZE_MAX && morph_slot == SIZE_MAX) continue;
    const Source* ss = skin_slot == SIZE_MAX ? nullptr : &SourceOf(skin_slot);
    const Source* ms = morph_slot == SIZE_MAX ? nullptr : &SourceOf(morph_slot);
    const size_t nv = p.positions.size();
    if (ss) {
      p.skin = skin;
      p.joints.resize(nv);
      p.weights.resize(nv);
    }
    if (ms) {
      p.morph_set = morph_set;
      p.targets.resize(ms->targets.size());
      for (size_t t = 0; t < ms->targets.size(); ++t) {
        p.targets[t].positions.resize(nv);
        if (!ms->targets[t].normals.empty() && !p.normals.empty()) p.targets[t].normals.resize(nv);
      }
    }
    const std::vector<Vec3> facing = FacingNormals(p.positions, p.indices);
    std::vector<uint8_t> exact(nv);
    ParallelFor(nv, threads, [&](size_t b, size_t e, unsigned) {
      for (size_t v = b; v < e; ++v) {
        const Source::Location at = ss ? ss->Locate(p.positions[v], facing[v]) : ms->Locate(p.positions[v], facing[v]);
        exact[v] = at.vertex != UINT32_MAX;
        if (ss) ss->Influences(at, p.joints[v], p.weights[v]);
        if (!ms) continue;
        const Source::Location mat = ms == ss ? at : ms->Locate(p.positions[v], facing[v]);
        for (size_t t = 0; t < p.targets.size(); ++t) {
          p.targets[t].positions[v] = Source::Delta(ms->targets[t].positions, mat);
          if (!p.targets[t].normals.empty()) p.targets[t].normals[v] = Source::Delta(ms->targets[t].normals, mat);
        }
      }
    });
    if (ss) {
      const size_t n_exact = size_t(std::count(exact.begin(), exact.end(), uint8_t(1)));
      st.exact_vertices += n_exact;
      st.nearest_vertices += nv - n_exact;
      ++st.skinned_primitives;
    }
    if (ms) ++st.morphed_primitives;
  }
}

void TransferSkin(const Scene& original, Scene& lod, const std::vector<int>& source, const SkinTransferOptions& options,
                  SkinTransferStats* stats) {
  SkinTransfer(original).Apply(lod, source, options, stats);
}

}  // namespace lodsmith
