#include "skin/skin_transfer.h"

#include <algorithm>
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
PositionKey KeyOf(const Vec3& v) {
  Vec3 c = v;
  for (float& x : c) x = x == 0 ? 0.0f : x;  // -0 and +0 are one position
  PositionKey k;
  std::memcpy(k.bits, c.data(), sizeof k.bits);
  return k;
}

}  // namespace

// The skinned triangles of some original primitives, one skin: a nearest-point grid over them and
// each vertex's influences.
struct SkinTransfer::Source {
  TriangleMesh mesh;
  std::vector<Joints> joints;
  std::vector<Vec4> weights;
  std::unordered_map<PositionKey, uint32_t, PositionHash> exact;  // position -> its first vertex
  std::unique_ptr<TriangleGrid> grid;

  explicit Source(const Scene& original, const std::vector<int>& primitives) {
    for (int pi : primitives) {
      const Primitive& p = original.primitives[size_t(pi)];
      const uint32_t base = uint32_t(mesh.positions.size());
      mesh.positions.insert(mesh.positions.end(), p.positions.begin(), p.positions.end());
      joints.insert(joints.end(), p.joints.begin(), p.joints.end());
      weights.insert(weights.end(), p.weights.begin(), p.weights.end());
      for (uint32_t i : p.indices) mesh.indices.push_back(base + i);
    }
    for (uint32_t v = 0; v < mesh.positions.size(); ++v) exact.emplace(KeyOf(mesh.positions[v]), v);
    grid = std::make_unique<TriangleGrid>(mesh);
  }

  // Returns whether the position was an original vertex's.
  bool Influences(const Vec3& at, Joints& j, Vec4& w) const {
    if (auto it = exact.find(KeyOf(at)); it != exact.end()) {
      j = joints[it->second];
      w = weights[it->second];
      return true;
    }
    const TriangleGrid::Hit hit = grid->Nearest({at[0], at[1], at[2]});
    std::array<std::pair<double, uint16_t>, 12> sum{};
    size_t n = 0;
    if (hit.triangle != UINT32_MAX)
      for (int c = 0; c < 3; ++c) {
        const uint32_t v = mesh.indices[3 * size_t(hit.triangle) + c];
        for (int k = 0; k < 4; ++k) {
          const double x = hit.bary[c] * weights[v][k];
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
      return false;
    }
    for (size_t k = 0; k < std::min<size_t>(n, 4); ++k) {
      j[k] = sum[k].second;
      w[k] = float(sum[k].first / total);
    }
    return false;
  }
};

SkinTransfer::SkinTransfer(const Scene& original)
    : original_(original), once_(new std::once_flag[original.primitives.size() + 1]), sources_(original.primitives.size() + 1) {
  bool one_skin = true;
  for (size_t i = 0; i < original.primitives.size(); ++i) {
    const int s = original.primitives[i].skin;
    if (s < 0) continue;
    all_.push_back(int(i));
    if (only_skin_ >= 0 && s != only_skin_) one_skin = false;
    only_skin_ = s;
  }
  if (!one_skin) all_.clear(), only_skin_ = -1;
}

SkinTransfer::~SkinTransfer() = default;

const SkinTransfer::Source& SkinTransfer::SourceOf(size_t slot) const {
  std::call_once(once_[slot], [&] {
    sources_[slot] = std::make_unique<Source>(original_, slot < original_.primitives.size() ? std::vector<int>{int(slot)} : all_);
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
  }
  if (original_.skins.empty()) return;
  if (options.skeleton) {
    lod.nodes = original_.nodes;
    lod.skins = original_.skins;
    lod.animations = original_.animations;
  }
  const unsigned threads = ResolveThreads(options.threads);
  for (size_t li = 0; li < lod.primitives.size(); ++li) {
    Primitive& p = lod.primitives[li];
    const int src = li < source.size() ? source[li] : -1;
    size_t slot = SIZE_MAX;
    int skin = -1;
    if (src >= 0 && size_t(src) < original_.primitives.size()) {
      if (original_.primitives[size_t(src)].skin >= 0) slot = size_t(src), skin = original_.primitives[size_t(src)].skin;
    } else if (!all_.empty()) {
      slot = original_.primitives.size(), skin = only_skin_;  // without a source: every skinned primitive, one skin
    }
    if (slot == SIZE_MAX || p.positions.empty()) {
      ++st.static_primitives;
      continue;
    }
    const Source& s = SourceOf(slot);
    p.skin = skin;
    p.joints.resize(p.positions.size());
    p.weights.resize(p.positions.size());
    std::vector<uint8_t> exact(p.positions.size());
    ParallelFor(p.positions.size(), threads, [&](size_t b, size_t e, unsigned) {
      for (size_t v = b; v < e; ++v) exact[v] = s.Influences(p.positions[v], p.joints[v], p.weights[v]);
    });
    const size_t n_exact = size_t(std::count(exact.begin(), exact.end(), uint8_t(1)));
    st.exact_vertices += n_exact;
    st.nearest_vertices += p.positions.size() - n_exact;
    ++st.skinned_primitives;
  }
}

void TransferSkin(const Scene& original, Scene& lod, const std::vector<int>& source, const SkinTransferOptions& options,
                  SkinTransferStats* stats) {
  SkinTransfer(original).Apply(lod, source, options, stats);
}

}  // namespace lodsmith
