#include "simplify/simplify.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <unordered_map>

#include "core/parallel.h"
#include "simplify/bucket_queue.h"

namespace lodsmith {
namespace {

using simplify_internal::BucketQueue;
using simplify_internal::HeapEntry;

using V3 = std::array<double, 3>;

V3 Sub(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
V3 Cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double Dot(const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double Len(const V3& a) { return std::sqrt(Dot(a, a)); }
// The normal of triangle (a, b, c), twice its area long.
V3 Normal(const V3& a, const V3& b, const V3& c) { return Cross(Sub(b, a), Sub(c, a)); }

// The largest eigenvalue of the symmetric 3x3 matrix {xx, yy, zz, xy, xz, yz} (closed form,
// O. K. Smith 1961).
double LargestEigenvalue(const std::array<double, 6>& m) {
  const double q = (m[0] + m[1] + m[2]) / 3;
  const double a = m[0] - q, b = m[1] - q, c = m[2] - q;
  const double p2 = a * a + b * b + c * c + 2 * (m[3] * m[3] + m[4] * m[4] + m[5] * m[5]);
  if (!(p2 > 0)) return q;
  const double p = std::sqrt(p2 / 6);
  const double b00 = a / p, b11 = b / p, b22 = c / p, b01 = m[3] / p, b02 = m[4] / p, b12 = m[5] / p;
  const double det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02);
  return q + 2 * p * std::cos(std::acos(std::clamp(det / 2, -1.0, 1.0)) / 3);
}

// Symmetric 4x4 plane quadric; w is the summed plane weight (for the RMS error report).
struct Quadric {
  double a2 = 0, ab = 0, ac = 0, ad = 0, b2 = 0, bc = 0, bd = 0, c2 = 0, cd = 0, d2 = 0, w = 0;

  void AddPlane(double a, double b, double c, double d, double weight) {
    a2 += weight * a * a, ab += weight * a * b, ac += weight * a * c, ad += weight * a * d;
    b2 += weight * b * b, bc += weight * b * c, bd += weight * b * d;
    c2 += weight * c * c, cd += weight * c * d, d2 += weight * d * d;
  }
  Quadric& operator+=(const Quadric& q) {
    a2 += q.a2, ab += q.ab, ac += q.ac, ad += q.ad, b2 += q.b2, bc += q.bc, bd += q.bd;
    c2 += q.c2, cd += q.cd, d2 += q.d2, w += q.w;
    return *this;
  }
  double Eval(const V3& p) const {
    const double x = p[0], y = p[1], z = p[2];
    const double r = a2 * x * x + 2 * ab * x * y + 2 * ac * x * z + 2 * ad * x + b2 * y * y + 2 * bc * y * z +
                     2 * bd * y + c2 * z * z + 2 * cd * z + d2;
    return r > 0 ? r : 0;
  }
  // Minimizer on the plane g . p = g0 (KKT system [A g; g^T 0] [p; mu] = [-b; g0], Gaussian
  // elimination with partial pivoting), when well conditioned.
  bool ConstrainedOptimum(const V3& g, double g0, V3* p) const {
    const double gl = std::sqrt(Dot(g, g));
    const double scale = std::max({a2, b2, c2});
    if (!(gl > 1e-300) || !(scale > 0)) return false;
    // Normalize the constraint row so its magnitude matches the quadric's.
    const double k = scale / gl;
    double m[4][5] = {{a2, ab, ac, g[0] * k, -ad},
                      {ab, b2, bc, g[1] * k, -bd},
                      {ac, bc, c2, g[2] * k, -cd},
                      {g[0] * k, g[1] * k, g[2] * k, 0, g0 * k}};
    for (int col = 0; col < 4; ++col) {
      int piv = col;
      for (int r = col + 1; r < 4; ++r)
        if (std::fabs(m[r][col]) > std::fabs(m[piv][col])) piv = r;
      if (!(std::fabs(m[piv][col]) > 1e-10 * scale)) return false;
      if (piv != col)
        for (int c = 0; c < 5; ++c) std::swap(m[piv][c], m[col][c]);
      for (int r = 0; r < 4; ++r) {
        if (r == col) continue;
        const double f = m[r][col] / m[col][col];
        for (int c = col; c < 5; ++c) m[r][c] -= f * m[col][c];
      }
    }
    for (int i = 0; i < 3; ++i) (*p)[i] = m[i][4] / m[i][i];
    return std::isfinite((*p)[0]) && std::isfinite((*p)[1]) && std::isfinite((*p)[2]);
  }
  // Minimizer of the quadric, when the 3x3 system is well conditioned.
  [[gnu::always_inline]] bool Optimum(V3* p) const {
    const double c00 = b2 * c2 - bc * bc, c01 = ac * bc - ab * c2, c02 = ab * bc - ac * b2;
    const double det = a2 * c00 + ab * c01 + ac * c02;
    const double scale = std::max({a2, b2, c2});
    if (!(std::fabs(det) > 1e-9 * scale * scale * scale) || scale <= 0) return false;
    const double c11 = a2 * c2 - ac * ac, c12 = ab * ac - a2 * bc, c22 = a2 * b2 - ab * ab;
    const double inv = -1.0 / det;
    (*p)[0] = inv * (c00 * ad + c01 * bd + c02 * cd);
    (*p)[1] = inv * (c01 * ad + c11 * bd + c12 * cd);
    (*p)[2] = inv * (c02 * ad + c12 * bd + c22 * cd);
    return std::isfinite((*p)[0]) && std::isfinite((*p)[1]) && std::isfinite((*p)[2]);
  }
};

enum Kind : uint8_t { kFree, kBorder, kSeam, kLocked, kHub };

// A vertex in more triangles than this (a hub: the apex of a huge fan, the spine of a "book" of
// triangles sharing one edge) is locked and in no pair: classifying, evaluating and checking the
// collapses around a vertex cost time in its triangle count, so pairs with it would make the
// run quadratic (a 100,000-page book ran for hours). Its neighbours still collapse among
// themselves. Real meshes stay far below (UV sphere poles: the slice count).
constexpr uint32_t kMaxValence = 1024;

// Faces whose unit normals have a dot product below this meet at a fold (InitialQuadric).
constexpr double kFoldCos = -0.5;

// Attribute slots per wedge: TEXCOORD_0 (2), normal (3), COLOR_0 (4), TEXCOORD_1 (2), TANGENT
// (4: the direction, then the bitangent's sign, which is part of the wedge key and so the same on
// both wedges an interpolation mixes).
constexpr int kAttr = 15;
constexpr int kUv = 0, kNormal = 2, kColor = 5, kUv1 = 9, kTangent = 11;

// Spreads the low 10 bits of x to the even bits.
uint32_t Spread2(uint32_t x) {
  x &= 0x3ff;
  x = (x | (x << 8)) & 0x00ff00ff;
  x = (x | (x << 4)) & 0x0f0f0f0f;
  x = (x | (x << 2)) & 0x33333333;
  x = (x | (x << 1)) & 0x55555555;
  return x;
}

int LongestAxis(const Box& box) {
  int axis = 0;
  for (int c = 1; c < 3; ++c)
    if (double(box.max[c]) - box.min[c] > double(box.max[axis]) - box.min[axis]) axis = c;
  return axis;
}

// Whether consecutive points jump far along the box's longest side: more than 1 in 64 steps
// longer than 1/64 of that side (an order along another axis, or none). Slabs cut along that
// side then share every cache line of the per-vertex arrays between lanes.
bool Scattered(const std::vector<Vec3>& points, const Box& box) {
  const int axis = LongestAxis(box);
  const double far = (double(box.max[axis]) - box.min[axis]) / 64;
  size_t jumps = 0;
  for (size_t v = 1; v < points.size(); ++v) jumps += std::fabs(double(points[v][axis]) - points[v - 1][axis]) > far;
  return jumps > points.size() / 64;
}

// rank[v]: v's place when the points are ordered in 1024 layers along the box's longest side,
// each layer in Morton order of the other two coordinates (1024^2), ties in index order: the
// partitioned phases cut slabs along that side, so a slab is one run of indices, and
// neighbours are close. An LSD radix sort of the 30-bit keys (stable).
std::vector<uint32_t> SpatialRanks(const std::vector<Vec3>& points, const Box& box) {
  const size_t n = points.size();
  const int axis = LongestAxis(box);
  auto cell = [&](const Vec3& q, int c) {
    const double extent = double(box.max[c]) - box.min[c];
    const double f = extent > 0 ? (double(q[c]) - box.min[c]) / extent : 0.0;
    return uint32_t(std::clamp(f * 1024.0, 0.0, 1023.0));
  };
  std::vector<uint64_t> keys(n), tmp(n);
  for (size_t v = 0; v < n; ++v) {
    const Vec3& q = points[v];
    const uint32_t key = cell(q, axis) << 20 | Spread2(cell(q, (axis + 1) % 3)) | Spread2(cell(q, (axis + 2) % 3)) << 1;
    keys[v] = uint64_t(key) << 32 | v;
  }
  constexpr int kDigit = 10;
  std::vector<size_t> count(size_t(1) << kDigit);
  for (int shift = 32; shift < 62; shift += kDigit) {
    std::fill(count.begin(), count.end(), 0);
    for (uint64_t k : keys) ++count[(k >> shift) & (count.size() - 1)];
    size_t acc = 0;
    for (size_t& c : count) acc += c, c = acc - c;
    for (uint64_t k : keys) tmp[count[(k >> shift) & (count.size() - 1)]++] = k;
    keys.swap(tmp);
  }
  std::vector<uint32_t> rank(n);
  for (size_t i = 0; i < n; ++i) rank[uint32_t(keys[i])] = uint32_t(i);
  return rank;
}

// The indices [0, n) ordered by key(i) (< buckets), stably: a counting sort.
template <typename Key>
std::vector<uint32_t> CountingOrder(size_t n, size_t buckets, Key key) {
  std::vector<uint32_t> at(buckets + 1, 0), order(n);
  for (size_t i = 0; i < n; ++i) ++at[key(i) + 1];
  for (size_t b = 0; b < buckets; ++b) at[b + 1] += at[b];
  for (size_t i = 0; i < n; ++i) order[at[key(i)]++] = uint32_t(i);
  return order;
}

// Open-addressing weld: ids[i] = the first j <= i with equal(i, j). hash(i) and equal(i, j).
template <typename Hash, typename Equal>
std::vector<uint32_t> Weld(size_t count, Hash hash, Equal equal) {
  size_t cap = 16;
  while (cap < count * 2) cap <<= 1;
  std::vector<uint32_t> table(cap, UINT32_MAX), ids(count);
  for (size_t i = 0; i < count; ++i) {
    size_t h = hash(i) & (cap - 1);
    for (;;) {
      const uint32_t j = table[h];
      if (j == UINT32_MAX) {
        table[h] = uint32_t(i);
        ids[i] = uint32_t(i);
        break;
      }
      if (equal(i, j)) {
        ids[i] = ids[j];
        break;
      }
      h = (h + 1) & (cap - 1);
    }
  }
  return ids;
}

uint32_t FloatKey(float f) {
  if (f == 0) f = 0;  // -0 == +0
  uint32_t u;
  std::memcpy(&u, &f, 4);
  return u;
}

size_t HashWords(const uint32_t* w, int n) {
  uint64_t h = 1469598103934665603ull;
  for (int i = 0; i < n; ++i) h = (h ^ w[i]) * 1099511628211ull, h ^= h >> 29;
  return size_t(h);
}

struct Candidate {
  double cost = std::numeric_limits<double>::infinity();
  double error = 0;  // RMS plane distance (normalized units) at p
  int mode = -1;     // 0: u -> v, 1: v -> u, 2: both to p
  V3 p{};
};

struct EdgeInfo {
  uint32_t tris[2];
  int count = 0;
  bool border = false, seam = false;
};

// What a pop did (for merging the lanes of a partitioned phase in key order).
enum class Popped : uint8_t { kNothing, kCollapsed, kStop };

// One lane of the collapse loop: a queue over the pairs it owns and its own scratch, so lanes of
// disjoint regions run side by side. The serial loop is one lane owning every vertex.
struct Lane {
  static constexpr uint8_t kAll = 254;
  uint8_t region = kAll;  // owns the pairs whose both ends lie inside this region (or all)
  uint32_t arena = 0;     // arena it appends triangle lists to
  BucketQueue queue;
  std::vector<uint32_t> mark;  // scratch marks (epochs) per vertex
  uint32_t epoch = 0;
  uint32_t clock = 0;        // collapses so far (see Simplifier::memo_)
  size_t invalidated = 0;    // roughly the stale entries in the queue
  size_t removed = 0;        // triangles removed by this lane's collapses
  double max_error = 0;      // largest collapse error
  SimplifyStats stats;
  // A partitioned chunk keeps every pop (to merge the lanes in key order), every collapse (to redo
  // or record it) and, while `undoable`, what each collapse overwrote (to step back to a target).
  bool logging = false, undoable = false;
  struct Pop {
    HeapEntry entry;
    Popped kind;
    uint8_t removed;
  };
  struct Done {
    uint32_t u, v;
    Candidate c;
    EdgeInfo e;
  };
  struct Undo {
    uint32_t a, b, tris[2], vcount_a, vcount_b;
    uint64_t vstart_b;
    int count;
    V3 pos_b;
    Quadric quadric_b;
    double max_error;
    uint8_t moved_b, attrs;
    uint32_t wb[2];
    float attr[2][kAttr];
    size_t corners;  // start of its (corner, old wedge) pairs in `corners`
  };
  std::vector<Pop> pops;
  // Whether this chunk's pops ended at the error bound (the lane pops no further).
  bool HitErrorBound() const { return !pops.empty() && pops.back().kind == Popped::kStop; }
  std::vector<Done> done;
  std::vector<Undo> undo;
  std::vector<uint32_t> corners;
};

class Simplifier {
 public:
  Simplifier(const std::vector<Primitive>& input, const SimplifyOptions& options) : in_(input), opt_(options) {}

  Status Run(const std::vector<size_t>& targets, std::vector<Lod>* out, SimplifyStats* stats);
  Status Replay(const std::vector<CollapseRecord>& record, size_t collapses, Lod* out);

 private:
  Status Build();
  // Vertex triangle lists, the per-vertex arrays, and every vertex's kind and quadric (reads
  // tri_plane_).
  void BuildTopology();
  // Double-sided cards: see the definition. Whether any back triangle was split off (then the
  // topology is built again).
  bool SplitBackSheets();
  bool DropRepeatedTriangles();
  // fn(t1, t2) for every two triangles at a vertex Classify marked in stacked_ (where repeats and
  // double-sided twins are; hubs aside, kMaxValence bounds the search), once per such vertex
  // they share.
  template <typename Fn>
  void ForTrianglePairsAtStackedVertices(Fn fn) const {
    for (size_t u = 0; u < pos_.size(); ++u) {
      if (!stacked_[u]) continue;
      const uint32_t* list = List(uint32_t(u));
      for (uint32_t i = 0; i < vcount_[u]; ++i)
        for (uint32_t j = i + 1; j < vcount_[u]; ++j) fn(list[i], list[j]);
    }
  }
  // Whether t2 has t1's vertices in t1's cyclic order (a repeat), or with `reversed` in the
  // opposite one (a twin).
  bool SameCorners(uint32_t t1, uint32_t t2, bool reversed) const {
    const uint32_t* a = &tri_v_[3 * size_t(t1)];
    const uint32_t* b = &tri_v_[3 * size_t(t2)];
    for (int k = 0; k < 3; ++k)
      if (b[k] == a[0]) return b[(k + 1) % 3] == a[reversed ? 2 : 1] && b[(k + 2) % 3] == a[reversed ? 1 : 2];
    return false;
  }
  void Classify(uint32_t u);
  // Whether u and v may form a pair: not both locked, neither a hub.
  bool Pairable(uint32_t u, uint32_t v) const {
    return kind_[u] != kHub && kind_[v] != kHub && !(kind_[u] == kLocked && kind_[v] == kLocked);
  }
  // Whether u is plainly free: see Classify.
  bool ClosedFanOfOneGroup(uint32_t u) const;
  // A fold edge: where the surface turns back on itself, its two faces' unit normals less than
  // kFoldCos apart (120 degrees), as along the outline of a zero-thickness fin or of a card
  // closed at its rim. Both faces lie in nearly one plane, so their quadrics let an outline vertex
  // slide anywhere in it; a perpendicular plane along the edge (as on open borders) keeps the
  // outline. Without it the first, nearly free collapses cut the outline's notches (WusonOBJ:
  // 7.7 cm off the original at 50%, 2.1% of the diagonal). `dir`: the plane holds the edge and
  // is normal to it (the two normals' difference).
  struct Fold {
    uint32_t v;
    V3 dir;
  };
  bool IsFold(uint32_t t0, uint32_t t1) const {
    const std::array<double, 5>&p0 = tri_plane_[t0], &p1 = tri_plane_[t1];
    return p0[0] * p1[0] + p0[1] * p1[1] + p0[2] * p1[2] < kFoldCos;
  }
  template <typename Border>
  void InitialQuadric(uint32_t u, bool any_border, Border border, const std::vector<Fold>& folds);
  bool FindEdge(uint32_t u, uint32_t v, EdgeInfo* e) const;
  // The best collapse of edge (u, v); `edge` (optional) receives the edge's topology.
  Candidate Evaluate(uint32_t u, uint32_t v, EdgeInfo* edge = nullptr) const;
  bool CanMove(uint32_t x, const EdgeInfo& e) const {
    switch (kind_[x]) {
      case kFree: return true;
      case kBorder: return e.border;
      case kSeam: return e.seam;
      default: return false;
    }
  }
  uint32_t WedgeAt(uint32_t t, uint32_t vertex) const {
    for (int c = 0; c < 3; ++c)
      if (tri_v_[3 * t + c] == vertex) return tri_[3 * t + c];
    return UINT32_MAX;
  }
  double AttrDistance2(uint32_t w, const float* s) const;
  bool Valid(Lane& lane, uint32_t a, uint32_t b, const V3& p, bool move_b, const EdgeInfo& e);
  void Collapse(Lane& lane, uint32_t u, uint32_t v, const Candidate& c, const EdgeInfo& e);
  // Collapse plus the lane's counters; Undo reverts the lane's last undoable collapse exactly.
  void Apply(Lane& lane, uint32_t u, uint32_t v, const Candidate& c, const EdgeInfo& e);
  void Undo(Lane& lane);
  void PushEdgesOf(Lane& lane, uint32_t x, uint32_t skip);
  void Push(Lane& lane, uint32_t u, uint32_t v);
  // Parts (see simplify.h): FindParts numbers the connected parts of the current mesh (part_*_);
  // SeedParts finds them and queues the removal of each but the costliest, at its cost
  // (HeapEntry{cost, part, kPartEntry}), noting in the record where the parts were found.
  uint32_t FindParts(std::vector<uint32_t>* part_of = nullptr);  // part_of: each vertex's (UINT32_MAX: dead)
  void SeedParts(Lane& lane);
  // Removes what is left of a part; the triangles that went.
  size_t RemovePart(uint32_t part);
  size_t PartTriangles(uint32_t part) const;  // its live triangles
  double LowerBound(uint32_t u, uint32_t v) const;
  // Whether the lane may move x (x lies inside its region).
  bool Owns(const Lane& lane, uint32_t x) const { return lane.region == Lane::kAll || region_[x] == lane.region; }
  // One pop of the lane's queue: stale, re-queued, rejected, collapsed, a part removed (kCollapsed;
  // *removed: the triangles that went), or the error bound hit.
  Popped Step(Lane& lane, size_t* removed);
  // Appends u's pairs with the neighbours `take` accepts (not two locked vertices), once each,
  // as (lower, higher vertex) keyed at their lower bound.
  template <typename Take>
  void KeyPairsOf(uint32_t u, Take take, std::vector<HeapEntry>& part) const {
    if (!plain_.empty() && plain_[u]) {
      // A closed fan walked once (ClosedFanOfOneGroup): each neighbour is the next corner after u
      // in exactly one of its triangles, so no pair repeats.
      ForTris(u, [&](uint32_t t) {
        int k = 0;
        while (tri_v_[3 * size_t(t) + k] != u) ++k;
        const uint32_t v = tri_v_[3 * size_t(t) + (k + 1) % 3];
        if (!Pairable(u, v) || !take(v)) return;
        const uint32_t a = std::min(u, v), b = std::max(u, v);
        part.push_back({Key(LowerBound(a, b), a, b), a, b, version_[a], version_[b]});
      });
      return;
    }
    const size_t first = part.size();
    ForTris(u, [&](uint32_t t) {
      for (int c = 0; c < 3; ++c) {
        const uint32_t v = tri_v_[3 * t + c];
        if (v == u || !Pairable(u, v) || !take(v)) continue;
        const uint32_t a = std::min(u, v), b = std::max(u, v);
        bool seen = false;
        for (size_t i = first; i < part.size() && !seen; ++i) seen = part[i].u == a && part[i].v == b;
        if (!seen) part.push_back({Key(LowerBound(a, b), a, b), a, b, version_[a], version_[b]});
      }
    });
  }
  // Fills the lanes' queues with every owned pair of the current mesh, keyed afresh.
  void Seed(std::vector<Lane>& lanes);
  // Fills the lanes' queues of a loop after a partitioned phase: the live entries the phase's
  // queues held at its end (`carried`: keys already evaluated stay, so a pair the phase found
  // dear is not evaluated again unless it comes up), each to the lane owning its pair (dropped
  // where the pair touches a new cut), and, keyed afresh, every pair of the vertices that were
  // on the phase's cuts (`was_cut`: never queued there) or had a pair rejected.
  void Reseed(std::vector<Lane>& lanes, std::vector<HeapEntry>&& carried, const std::vector<uint8_t>& was_cut);
  // Slab regions for a partitioned phase (slabs - 1 cuts along the longest axis, or slabs cuts
  // shifted by half a slab on odd phases) and one lane each; vertices on a cut get kBorderRegion.
  void Partition(size_t slabs, size_t phase);
  // Rewrites every live triangle list into arena 0 and drops the lanes' arenas.
  void CompactLists();
  // A fresh loop (a phase, or the single queue) on `lanes`: earlier evaluations no longer count.
  void StartLoop(std::vector<Lane>& lanes);
  void Emit(size_t target, Lod* lod) const;
  // Emits every target the current count has reached (all: every remaining one).
  void EmitReached(bool all);
  void Record(const Lane::Done& d, size_t triangles);
  // Cancellation and progress.
  Status Poll();
  // One partitioned phase; *ended: it reached its end, the last target or the error bound (*stopped),
  // rather than running out of candidates (then the rest goes to one queue: no string of phases
  // that each find a few collapses along the last cuts). Its queues are left in carried_ and its
  // cuts in was_cut_, for the next loop's Reseed.
  Status RunPartitioned(size_t slabs, size_t phase, bool* ended, bool* stopped);
  std::vector<HeapEntry> carried_;
  std::vector<uint8_t> was_cut_;
  // Partitioned phases: every lane pops while its next key is at most tau, logging (undoable).
  // A lane also stops after `budget` collapses. `resume`: go on with the logs of the chunk so far
  // to a higher tau (the same pops as one chunk to that tau; lanes that hit the error bound stay).
  void RunChunk(float tau, size_t budget, bool resume = false);
  // Where the lanes' logged pops, merged in key order, cross a target or the error bound (each
  // cut: the collapses of each lane before it); `merged`: the collapses in that order up to the
  // last cut or the chunk's end, when a record is kept.
  struct Cut {
    std::vector<size_t> at;
    bool terminal = false;  // the last target or the error bound
    bool stop = false;      // the error bound: every remaining target is emitted here
  };
  struct Merged {
    uint32_t lane, index;
    size_t triangles;  // after it
  };
  std::vector<Cut> MergeChunk(std::vector<Merged>* merged);
  // Undoes or redoes each lane's logged collapses from at[l] to to[l].
  void MoveLanesTo(std::vector<size_t>& at, const std::vector<size_t>& to);

  // Vertex x's triangle list (dead triangles included): vstart_ holds the arena in its top bits.
  static constexpr int kArenaShift = 48;
  const uint32_t* List(uint32_t x) const {
    const uint64_t s = vstart_[x];
    return arenas_[s >> kArenaShift].data() + (s & ((uint64_t(1) << kArenaShift) - 1));
  }
  template <typename Fn>
  void ForTris(uint32_t x, Fn fn) const {
    const uint32_t* list = List(x);
    for (uint32_t i = 0; i < vcount_[x]; ++i)
      if (tri_alive_[list[i]]) fn(list[i]);
  }

  const std::vector<Primitive>& in_;
  const SimplifyOptions& opt_;

  // Normalization: position = origin + scale * normalized.
  V3 origin_{};
  double scale_ = 1;

  // Vertices (welded positions).
  std::vector<V3> pos_;
  std::vector<Vec3> pos_orig_;  // bit-exact output for vertices that never moved
  std::vector<uint8_t> moved_, alive_, kind_;
  // Build's scratch: Classify found an edge at the vertex in three or more triangles, or in two
  // with the same three corners (a lone triangle listed twice, or double-sided).
  std::vector<uint8_t> stacked_;
  // Until the first queue is seeded: the vertex's fan passed ClosedFanOfOneGroup (KeyPairsOf).
  std::vector<uint8_t> plain_;
  // Rejected pairs wait for a ring change of either end: blocked_[x] is 1 when x's rejected
  // partners are in rejected_[2x], rejected_[2x + 1] (UINT32_MAX: empty), 2 when there were more
  // (then every pair of x is keyed again).
  std::vector<uint8_t> blocked_;
  std::vector<uint32_t> rejected_;
  void Reject(uint32_t x, uint32_t partner) {
    uint8_t& b = blocked_[x];
    uint32_t* r = &rejected_[2 * size_t(x)];
    if (b == 2 || r[0] == partner || r[1] == partner) return;
    b = 1;
    if (r[0] == UINT32_MAX) r[0] = partner;
    else if (r[1] == UINT32_MAX) r[1] = partner;
    else b = 2;
  }
  void Unblock(uint32_t x) {
    blocked_[x] = 0;
    rejected_[2 * size_t(x)] = rejected_[2 * size_t(x) + 1] = UINT32_MAX;
  }
  std::vector<uint16_t> version_;  // bumped when the vertex changes or dies (wraps: see HeapEntry)
  std::vector<Quadric> quadric_;
  std::vector<uint64_t> vstart_;
  std::vector<uint32_t> vcount_;
  std::vector<std::vector<uint32_t>> arenas_;  // 0: the base; a partitioned phase adds one per lane
  // Partitioned phases: the lane region of each vertex (kBorderRegion: on a cut, frozen).
  static constexpr uint8_t kBorderRegion = 255, kNoRegion = 253;
  std::vector<uint8_t> region_;
  std::vector<uint8_t> tri_slab_;  // Partition's scratch: each live triangle's slab

  // Wedges (attribute vertices).
  std::vector<uint32_t> wedge_vertex_, wedge_prim_;
  // Wedges that differ only by their normal share a group: topology (kinds, seams) is decided on
  // groups, so hard normal edges never block collapses; each normal wedge keeps its own normal.
  std::vector<uint32_t> wedge_group_;
  std::vector<float> attr_;                    // kAttr per wedge
  std::vector<std::array<float, kAttr>> weights_;  // per primitive
  std::vector<uint8_t> prim_has_normals_, prim_has_uv_, prim_has_uv1_, prim_has_colors_, prim_has_tangents_, prim_weighted_;
  bool any_tangents_ = false;
  bool any_weighted_ = false;
  // Skinning (SimplifyOptions::skin_weight > 0 and a skinned input): each wedge's four
  // influences, a joint named by (its primitive's skin << 16 | joint) so skins do not mix; a
  // static primitive's wedges have none.
  struct WedgeSkin {
    uint32_t joint[4];
    float weight[4];
  };
  std::vector<WedgeSkin> skin_;
  bool skinned_ = false;
  double SkinDistance2(uint32_t a, uint32_t b) const;
  // Morph targets (SimplifyOptions::morph_weight > 0 and a morphed input): each wedge's source
  // vertex in its primitive, whose displacements are read from the input (Primitive::targets).
  std::vector<uint32_t> morph_local_;
  bool morphed_ = false;
  double MorphDistance2(uint32_t a, uint32_t b) const;

  // Triangles (wedge triples).
  std::vector<uint32_t> tri_;
  std::vector<uint32_t> tri_v_;  // the vertex of each corner (= wedge_vertex_[tri_[i]], kept in step)
  std::vector<uint8_t> tri_alive_;
  size_t alive_tris_ = 0;
  // Build's scratch: each triangle's unit normal, plane offset (-n . first corner) and edge
  // cross product length (twice its area; not above 0: degenerate), for its corners' quadrics.
  std::vector<std::array<double, 5>> tri_plane_;

  // A pair's queue key: its cost as a float, except that free pairs (a cost under the smallest
  // normal float: flat regions, where every collapse costs exactly 0) are keyed by a positive
  // denormal, so they all still come before every pair that costs something, ordered by the size
  // of the two fans (their triangle lists, which grow as a vertex absorbs its neighbours), then
  // by edge length (the top bits of the squared length's float, whose bits order like its
  // value). Without it they came in index order, and on a finely tessellated flat face (a box's
  // marching-cubes remesh, CAD) one vertex absorbed its neighbours one after another: fans of
  // hundreds of triangles, 200 pushes per collapse, 24 s for 190 k triangles.
  float Key(double cost, uint32_t u, uint32_t v) const {
    const float key = float(cost);
    if (key >= std::numeric_limits<float>::min()) return key;
    const V3 &a = pos_[u], &b = pos_[v];
    const float len2 = float((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]));
    uint32_t len_bits = 0;
    std::memcpy(&len_bits, &len2, 4);
    const uint32_t fans = std::min<uint32_t>(vcount_[u] + vcount_[v], 511);
    const uint32_t bits = std::max<uint32_t>(fans << 14 | len_bits >> 17, 1);  // < 2^23: a positive denormal
    float out = 0;
    std::memcpy(&out, &bits, 4);
    return out;
  }
  void HeapPush(Lane& lane, double cost, uint32_t u, uint32_t v) {
    lane.queue.Push({Key(cost, u, v), u, v, version_[u], version_[v]});
    ++lane.stats.heap_pushes;
  }
  // Whether an entry was keyed on the current state of both its vertices (a vertex's version
  // changes when it changes or dies).
  bool Live(const HeapEntry& x) const {
    if (x.v == kPartEntry) return part_alive_[x.u] != 0;
    return version_[x.u] == x.ver_u && version_[x.v] == x.ver_v;
  }
  // Parts, from SeedParts: each part's vertices (CSR), the RMS distance of its surface to its
  // principal axis (its removal's error, normalized units), whether it is still there.
  static constexpr uint32_t kPartEntry = UINT32_MAX;  // HeapEntry::v of a part's removal
  std::vector<uint32_t> part_start_, part_verts_;
  std::vector<double> part_error_;
  std::vector<uint8_t> part_alive_;
  // has_back_[v]: v + 1 is the back copy of v (SplitBackSheets); a card's two sides are one part.
  std::vector<uint8_t> has_back_;
  // The last evaluation of a re-queued pair (u, memo_[u].v), valid while no collapse changed
  // the neighbourhood of u or v: changed_[x] is the clock_ (collapse count) when x last changed
  // (x kept a collapse, is in the ring of the vertex that did, or lost a triangle to it).
  struct Evaluation {
    uint32_t v = UINT32_MAX, clock = 0;
    Candidate c;
    EdgeInfo e;
  };
  // Clocks are per lane: a lane stamps only vertices it owns; each loop's lanes start at
  // clock_base_, after every earlier loop's clocks, so a memo from an earlier loop never counts.
  std::vector<Evaluation> memo_;
  std::vector<uint32_t> changed_;
  uint32_t clock_base_ = 0;
  double max_error_ = 0;
  SimplifyStats stats_;
  // Lanes of the partitioned phases (kept: their marks are sized once).
  static constexpr size_t kMaxSlabs = 8;
  std::vector<Lane> lanes_;
  // Targets of the run: served in order_ (largest first), next_ is the next to emit.
  std::vector<size_t> targets_, order_;
  size_t next_ = 0, start_tris_ = 0;
  std::vector<Lod>* out_ = nullptr;
  void AddStats(const SimplifyStats& s) {
    stats_.collapses += s.collapses, stats_.rejected += s.rejected, stats_.heap_pushes += s.heap_pushes;
    stats_.parts_removed += s.parts_removed;
    stats_.stale_pops += s.stale_pops, stats_.requeued += s.requeued, stats_.reused += s.reused;
  }
};

Status Simplifier::Build() {
  // Gather all source vertices with a global index.
  size_t total = 0;
  std::vector<size_t> base(in_.size());
  for (size_t p = 0; p < in_.size(); ++p) {
    const Primitive& pr = in_[p];
    base[p] = total;
    total += pr.positions.size();
    if (pr.indices.size() % 3) return InvalidArgument("primitive " + std::to_string(p) + ": index count not a multiple of 3");
    for (uint32_t i : pr.indices)
      if (i >= pr.positions.size()) return OutOfRange("primitive " + std::to_string(p) + ": index " + std::to_string(i) + " out of range");
    for (const Vec3& q : pr.positions)
      if (!std::isfinite(q[0]) || !std::isfinite(q[1]) || !std::isfinite(q[2]))
        return InvalidArgument("primitive " + std::to_string(p) + ": non-finite position");
    if ((!pr.normals.empty() && pr.normals.size() != pr.positions.size()) ||
        (!pr.uv0.empty() && pr.uv0.size() != pr.positions.size()) ||
        (!pr.uv1.empty() && pr.uv1.size() != pr.positions.size()) ||
        (!pr.colors.empty() && pr.colors.size() != pr.positions.size()) ||
        (!pr.tangents.empty() && pr.tangents.size() != pr.positions.size()))
      return InvalidArgument("primitive " + std::to_string(p) + ": attribute count differs from position count");
    if (!pr.tangents.empty() && pr.normals.empty())
      return InvalidArgument("primitive " + std::to_string(p) + ": tangents without normals");
  }
  if (total >= UINT32_MAX / 2) return ResourceExhausted("too many vertices");
  std::vector<const Vec3*> src_pos(total);
  std::vector<uint32_t> src_prim(total), src_local(total);
  for (size_t p = 0; p < in_.size(); ++p)
    for (size_t i = 0; i < in_[p].positions.size(); ++i) {
      src_pos[base[p] + i] = &in_[p].positions[i];
      src_prim[base[p] + i] = uint32_t(p);
      src_local[base[p] + i] = uint32_t(i);
    }

  // Welded positions.
  auto pkey = [&](size_t i, uint32_t* k) {
    for (int c = 0; c < 3; ++c) k[c] = FloatKey((*src_pos[i])[c]);
  };
  std::vector<uint32_t> pid = Weld(
      total, [&](size_t i) { uint32_t k[3]; pkey(i, k); return HashWords(k, 3); },
      [&](size_t i, size_t j) { uint32_t a[3], b[3]; pkey(i, a); pkey(j, b); return std::memcmp(a, b, 12) == 0; });
  std::vector<uint32_t> vertex_of(total);
  {
    std::vector<uint32_t> compact(total, UINT32_MAX);
    for (size_t i = 0; i < total; ++i) {
      if (compact[pid[i]] == UINT32_MAX) {
        compact[pid[i]] = uint32_t(pos_orig_.size());
        pos_orig_.push_back(*src_pos[i]);
      }
      vertex_of[i] = compact[pid[i]];
    }
  }
  const size_t nv = pos_orig_.size();
  Box box = BoundsOf(pos_orig_);
  // Large meshes whose vertices come in no order along the longest side (where the partitioned
  // phases cut) are renumbered spatially (SpatialRanks), so each slab's vertices are one run in
  // memory and neighbours are close (measured: a 1.1 M-triangle remesh numbered along another
  // axis took 1.3x as long, one lane's vertices spread through every cache line). Others keep
  // their first-occurrence numbering.
  size_t input_triangles = 0;
  for (const Primitive& pr : in_) input_triangles += pr.indices.size() / 3;
  const bool large = opt_.partition_triangles > 0 && input_triangles >= opt_.partition_triangles;
  const bool spatial = large && Scattered(pos_orig_, box);
  if (spatial) {
    const std::vector<uint32_t> rank = SpatialRanks(pos_orig_, box);
    std::vector<Vec3> sorted(nv);
    for (size_t v = 0; v < nv; ++v) sorted[rank[v]] = pos_orig_[v];
    pos_orig_ = std::move(sorted);
    for (uint32_t& v : vertex_of) v = rank[v];
    stats_.renumbered_vertices = true;
  }
  for (int c = 0; c < 3; ++c) origin_[c] = box.min[c];
  scale_ = std::max({double(box.max[0]) - box.min[0], double(box.max[1]) - box.min[1], double(box.max[2]) - box.min[2]});
  if (!(scale_ > 0)) scale_ = 1;
  pos_.resize(nv);
  for (size_t v = 0; v < nv; ++v)
    for (int c = 0; c < 3; ++c) pos_[v][c] = (double(pos_orig_[v][c]) - origin_[c]) / scale_;

  // Wedges: same vertex, primitive, UV sets and colour; normals clustered by crease angle.
  prim_has_normals_.resize(in_.size());
  prim_has_uv_.resize(in_.size());
  prim_has_uv1_.resize(in_.size());
  prim_has_colors_.resize(in_.size());
  prim_has_tangents_.resize(in_.size());
  weights_.assign(in_.size(), {});
  for (size_t p = 0; p < in_.size(); ++p) {
    prim_has_normals_[p] = !in_[p].normals.empty();
    prim_has_uv_[p] = !in_[p].uv0.empty();
    prim_has_uv1_[p] = !in_[p].uv1.empty();
    prim_has_colors_[p] = !in_[p].colors.empty();
    prim_has_tangents_[p] = !in_[p].tangents.empty();
    any_tangents_ |= prim_has_tangents_[p] != 0;
    for (int c = 0; c < 2; ++c) weights_[p][kUv + c] = prim_has_uv_[p] ? float(opt_.uv_weight) : 0.f;
    for (int c = 0; c < 3; ++c) weights_[p][kNormal + c] = prim_has_normals_[p] ? float(opt_.normal_weight) : 0.f;
    for (int c = 0; c < 4; ++c) weights_[p][kColor + c] = prim_has_colors_[p] ? float(opt_.color_weight) : 0.f;
    for (int c = 0; c < 2; ++c) weights_[p][kUv1 + c] = prim_has_uv1_[p] ? float(opt_.uv_weight) : 0.f;
    prim_weighted_.push_back(std::any_of(weights_[p].begin(), weights_[p].end(), [](float x) { return x > 0; }));
    any_weighted_ |= prim_weighted_.back() != 0;
    const Primitive& pr = in_[p];
    if (pr.skin >= 0 && (pr.skin > 0xffff || pr.joints.size() != pr.positions.size() || pr.weights.size() != pr.positions.size()))
      return InvalidArgument("primitive " + std::to_string(p) + ": skin data does not match its vertices");
    skinned_ |= pr.skin >= 0 && opt_.skin_weight > 0;
    for (const MorphTarget& t : pr.targets)
      if (t.positions.size() != pr.positions.size())
        return InvalidArgument("primitive " + std::to_string(p) + ": a morph target does not match its vertices");
    morphed_ |= !pr.targets.empty() && opt_.morph_weight > 0;
  }
  auto wkey = [&](size_t i, uint32_t* k) {  // 11 words
    const Primitive& pr = in_[src_prim[i]];
    const uint32_t l = src_local[i];
    k[0] = vertex_of[i];
    k[1] = src_prim[i];
    k[2] = pr.uv0.empty() ? 0 : FloatKey(pr.uv0[l][0]);
    k[3] = pr.uv0.empty() ? 0 : FloatKey(pr.uv0[l][1]);
    for (int c = 0; c < 4; ++c) k[4 + c] = pr.colors.empty() ? 0 : FloatKey(pr.colors[l][c]);
    k[8] = pr.uv1.empty() ? 0 : FloatKey(pr.uv1[l][0]);
    k[9] = pr.uv1.empty() ? 0 : FloatKey(pr.uv1[l][1]);
    k[10] = pr.tangents.empty() ? 0 : pr.tangents[l][3] < 0 ? 2 : 1;  // a mirrored chart's tangents are a seam
  };
  std::vector<uint32_t> gid;
  if (std::any_of(in_.begin(), in_.end(), [](const Primitive& pr) {
        return !pr.uv0.empty() || !pr.uv1.empty() || !pr.colors.empty() || !pr.tangents.empty();
      })) {
    gid = Weld(
        total, [&](size_t i) { uint32_t k[11]; wkey(i, k); return HashWords(k, 11); },
        [&](size_t i, size_t j) { uint32_t a[11], b[11]; wkey(i, a); wkey(j, b); return std::memcmp(a, b, 44) == 0; });
  } else {
    // Without UVs, colours and tangents (scans, remeshes, the voxel method's surfaces) the key is the
    // (vertex, primitive) pair: the same first occurrences as the weld, from one array. A
    // primitive's sources are one run of indices, so an entry below the run is an earlier one's.
    gid.resize(total);
    std::vector<uint32_t> first(nv, UINT32_MAX);
    for (size_t p = 0; p < in_.size(); ++p)
      for (size_t i = base[p]; i < base[p] + in_[p].positions.size(); ++i) {
        uint32_t& f = first[vertex_of[i]];
        if (f == UINT32_MAX || f < base[p]) f = uint32_t(i);
        gid[i] = f;
      }
  }
  const double cos_crease = std::cos(opt_.crease_angle_degrees * M_PI / 180.0);
  std::vector<uint32_t> wedge_of(total, UINT32_MAX);
  std::vector<uint32_t> group_head(total, UINT32_MAX), next_in_group;  // wedges of a group, linked
  std::vector<Vec3> first_normal;
  for (auto* w : {&wedge_vertex_, &wedge_prim_, &wedge_group_, &next_in_group}) w->reserve(total);
  first_normal.reserve(total);
  // Wedges are numbered as their sources come: in vertex order where the vertices were
  // renumbered (a counting sort, stable), else in source order.
  std::vector<uint32_t> src_order;
  if (spatial) src_order = CountingOrder(total, nv, [&](size_t i) { return vertex_of[i]; });
  for (size_t k = 0; k < total; ++k) {
    const size_t i = spatial ? src_order[k] : k;
    const Primitive& pr = in_[src_prim[i]];
    const uint32_t l = src_local[i];
    Vec3 nrm{0, 0, 0};
    if (!pr.normals.empty()) nrm = pr.normals[l];
    uint32_t found = UINT32_MAX;
    for (uint32_t w = group_head[gid[i]]; w != UINT32_MAX; w = next_in_group[w]) {
      const Vec3& f = first_normal[w];
      const double d = double(f[0]) * nrm[0] + double(f[1]) * nrm[1] + double(f[2]) * nrm[2];
      if (pr.normals.empty() || d >= cos_crease * std::sqrt((double(f[0]) * f[0] + double(f[1]) * f[1] + double(f[2]) * f[2]) *
                                                            (double(nrm[0]) * nrm[0] + double(nrm[1]) * nrm[1] + double(nrm[2]) * nrm[2]))) {
        found = w;
        break;
      }
    }
    if (found == UINT32_MAX) {
      found = uint32_t(wedge_vertex_.size());
      wedge_vertex_.push_back(vertex_of[i]);
      wedge_prim_.push_back(src_prim[i]);
      wedge_group_.push_back(gid[i]);
      first_normal.push_back(nrm);
      next_in_group.push_back(group_head[gid[i]]);
      group_head[gid[i]] = found;
      attr_.resize(attr_.size() + kAttr, 0.f);
      if (skinned_) {
        WedgeSkin ws{};
        if (pr.skin >= 0)
          for (int c = 0; c < 4; ++c) ws.joint[c] = uint32_t(pr.skin) << 16 | pr.joints[l][c], ws.weight[c] = pr.weights[l][c];
        skin_.push_back(ws);
      }
      if (morphed_) morph_local_.push_back(l);
      float* a = &attr_[size_t(found) * kAttr];
      if (!pr.uv0.empty()) a[kUv] = pr.uv0[l][0], a[kUv + 1] = pr.uv0[l][1];
      if (!pr.uv1.empty()) a[kUv1] = pr.uv1[l][0], a[kUv1 + 1] = pr.uv1[l][1];
      if (!pr.colors.empty())
        for (int c = 0; c < 4; ++c) a[kColor + c] = pr.colors[l][c];
      if (!pr.tangents.empty()) a[kTangent + 3] = pr.tangents[l][3] < 0 ? -1.f : 1.f;
    }
    float* a = &attr_[size_t(found) * kAttr];
    for (int c = 0; c < 3; ++c) a[kNormal + c] += nrm[c];  // summed, normalized below
    if (!pr.tangents.empty())
      for (int c = 0; c < 3; ++c) a[kTangent + c] += pr.tangents[l][c];
    wedge_of[i] = found;
  }
  const size_t nw = wedge_vertex_.size();
  for (size_t w = 0; w < nw; ++w)
    for (int slot : {kNormal, kTangent}) {
      if (slot == kTangent && !any_tangents_) break;
      float* a = &attr_[w * kAttr + slot];
      const double l = std::sqrt(double(a[0]) * a[0] + double(a[1]) * a[1] + double(a[2]) * a[2]);
      if (l > 0)
        for (int c = 0; c < 3; ++c) a[c] = float(a[c] / l);
    }

  // Triangles; those with a repeated welded vertex are dropped.
  size_t corners = 0;
  for (const Primitive& pr : in_) corners += pr.indices.size();
  tri_.resize(corners);
  tri_v_.resize(corners);
  size_t kept = 0;  // corners written
  for (size_t p = 0; p < in_.size(); ++p) {
    const auto& idx = in_[p].indices;
    for (size_t t = 0; t + 2 < idx.size(); t += 3) {
      const uint32_t w0 = wedge_of[base[p] + idx[t]], w1 = wedge_of[base[p] + idx[t + 1]], w2 = wedge_of[base[p] + idx[t + 2]];
      const uint32_t a = wedge_vertex_[w0], b = wedge_vertex_[w1], c = wedge_vertex_[w2];
      if (a == b || b == c || a == c) {
        ++stats_.dropped_triangles;
        continue;
      }
      tri_[kept] = w0, tri_[kept + 1] = w1, tri_[kept + 2] = w2;
      tri_v_[kept] = a, tri_v_[kept + 1] = b, tri_v_[kept + 2] = c;
      kept += 3;
    }
  }
  tri_.resize(kept);
  tri_v_.resize(kept);
  // The source tables are done with: freed before the per-vertex and per-triangle arrays below.
  src_pos = {}, first_normal = {};
  for (auto* x : {&src_prim, &src_local, &pid, &vertex_of, &gid, &wedge_of, &group_head, &next_in_group, &src_order}) *x = {};
  const size_t nt = tri_.size() / 3;
  // Large meshes whose triangles come in no spatial order (consecutive ones far apart in the
  // vertex order) are renumbered by their lowest vertex (a stable counting sort), so a vertex's
  // triangles sit close in memory. They are emitted in this order.
  if (large) {
    auto low = [&](size_t t) { return std::min({tri_v_[3 * t], tri_v_[3 * t + 1], tri_v_[3 * t + 2]}); };
    size_t jumps = 0;
    for (size_t t = 1; t < nt; ++t) jumps += std::max(low(t), low(t - 1)) - std::min(low(t), low(t - 1)) > nv / 64;
    if (jumps > nt / 64) {
      const std::vector<uint32_t> order = CountingOrder(nt, nv, low);
      std::vector<uint32_t> tri(tri_.size()), tri_v(tri_v_.size());
      for (size_t o = 0; o < nt; ++o)
        for (int c = 0; c < 3; ++c) tri[3 * o + c] = tri_[3 * order[o] + c], tri_v[3 * o + c] = tri_v_[3 * order[o] + c];
      tri_ = std::move(tri), tri_v_ = std::move(tri_v);
      stats_.renumbered_triangles = true;
    }
  }
  tri_alive_.assign(nt, 1);
  alive_tris_ = nt;

  // Each triangle's plane once (its three corners' quadrics share it), then each vertex's kind
  // and quadric, which read the mesh and write only that vertex's entries.
  tri_plane_.resize(nt);
  ParallelFor(nt, opt_.threads, [&](size_t b, size_t e, unsigned) {
    for (size_t t = b; t < e; ++t) {
      const V3 &q0 = pos_[tri_v_[3 * t]], &q1 = pos_[tri_v_[3 * t + 1]], &q2 = pos_[tri_v_[3 * t + 2]];
      V3 n = Normal(q0, q1, q2);
      const double l = Len(n);
      if (l > 0)
        for (double& c : n) c /= l;
      tri_plane_[t] = {n[0], n[1], n[2], -Dot(n, q0), l};
    }
  });
  BuildTopology();
  if (DropRepeatedTriangles()) BuildTopology();
  if (SplitBackSheets()) BuildTopology();
  tri_plane_ = {};
  stacked_ = {};
  const size_t nv_split = pos_.size();
  for (size_t v = 0; v < nv_split; ++v) {
    if (vcount_[v] == 0) alive_[v] = 0;  // unreferenced
    switch (kind_[v]) {
      case kFree: ++stats_.free; break;
      case kBorder: ++stats_.border; break;
      case kSeam: ++stats_.seam; break;
      case kHub: ++stats_.hubs, ++stats_.locked; break;
      default: ++stats_.locked; break;
    }
  }
  stats_.vertices = nv_split;
  stats_.wedges = wedge_vertex_.size();
  stats_.input_triangles = tri_.size() / 3;
  return Status();
}

void Simplifier::BuildTopology() {
  const size_t nv = pos_.size(), nt = tri_.size() / 3;
  // Vertex -> triangle lists (CSR; later lists are appended to the arena).
  vcount_.assign(nv, 0);
  for (uint32_t w : tri_) ++vcount_[wedge_vertex_[w]];
  vstart_.resize(nv);
  size_t acc = 0;
  for (size_t v = 0; v < nv; ++v) vstart_[v] = acc, acc += vcount_[v];
  arenas_.assign(1, {});
  std::vector<uint32_t>& arena = arenas_[0];
  arena.resize(acc);
  arena.reserve(acc * 3);
  {
    std::vector<uint32_t> fill(nv, 0);
    for (size_t t = 0; t < nt; ++t)
      for (int c = 0; c < 3; ++c) {
        const uint32_t v = tri_v_[3 * t + c];
        arena[vstart_[v] + fill[v]++] = uint32_t(t);
      }
  }

  alive_.assign(nv, 1);
  moved_.assign(nv, 0);
  blocked_.assign(nv, 0);
  rejected_.assign(2 * nv, UINT32_MAX);
  plain_.assign(nv, 0);
  version_.assign(nv, 0);
  kind_.assign(nv, kLocked);
  quadric_.assign(nv, Quadric{});
  changed_.assign(nv, 0);
  stacked_.assign(nv, 0);
  ParallelFor(nv, opt_.threads, [&](size_t b, size_t e, unsigned) {
    for (size_t v = b; v < e; ++v) Classify(uint32_t(v));
  });
}

// A triangle listed twice (the same vertices in the same order: an export bug, a mesh merged or
// placed twice at one spot) adds nothing to the surface, but each of its edges is then in four
// triangles, so its vertices would lock and nothing there would simplify. Every repeat after the
// first in the same material is dropped (the triangles RepeatedTriangles finds by position and
// material, as the vertices are welded positions); one in another material may be a layer drawn
// over the first and stays. Repeats are looked for where SplitBackSheets looks for twins: at the
// vertices Classify marks as stacked, which every repeat has (one of a triangle with a neighbour
// puts an edge in three or more triangles; a lone triangle's two copies share all three corners).
bool Simplifier::DropRepeatedTriangles() {
  const size_t nt = tri_.size() / 3;
  auto material = [&](uint32_t t) { return in_[wedge_prim_[tri_[3 * size_t(t)]]].material; };
  std::vector<uint8_t> repeat;
  ForTrianglePairsAtStackedVertices([&](uint32_t t1, uint32_t t2) {
    if (material(t1) != material(t2) || !SameCorners(t1, t2, false)) return;
    if (repeat.empty()) repeat.assign(nt, 0);
    repeat[std::max(t1, t2)] = 1;
  });
  if (repeat.empty()) return false;
  size_t kept = 0;
  for (size_t t = 0; t < nt; ++t) {
    if (repeat[t]) {
      ++stats_.repeated_triangles;
      continue;
    }
    for (int c = 0; c < 3; ++c) tri_[3 * kept + c] = tri_[3 * t + c], tri_v_[3 * kept + c] = tri_v_[3 * t + c];
    tri_plane_[kept] = tri_plane_[t];
    ++kept;
  }
  tri_.resize(3 * kept);
  tri_v_.resize(3 * kept);
  tri_plane_.resize(kept);
  tri_alive_.assign(kept, 1);
  alive_tris_ = kept;
  return true;
}

// Double-sided cards (foliage, cloth, paper) are often modelled as a triangle and its twin: the
// same three vertices in the opposite order, on the front's vertices or on duplicates the weld
// merged. Every inner edge of such a card is in four triangles, so the card's vertices would lock
// and it would not simplify at all. The back triangles get vertices of their own instead (a copy
// of each vertex they touch, numbered right after it, and of each wedge they use): front and back
// become two open sheets that simplify side by side, their outlines kept as every border is (on
// original vertices). Twins are looked for at the vertices Classify marks as stacked (hubs aside:
// kMaxValence bounds this search too): every twin pair of a card with more than one triangle has
// a corner on an inner edge, which is in four triangles, and a lone triangle's two sides share
// all three corners. Of each pair the later triangle is the back one; a triangle is in one pair
// at most.
bool Simplifier::SplitBackSheets() {
  const size_t nv = pos_.size(), nt = tri_.size() / 3;
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  ForTrianglePairsAtStackedVertices([&](uint32_t t1, uint32_t t2) {
    if (SameCorners(t1, t2, true)) pairs.emplace_back(std::min(t1, t2), std::max(t1, t2));
  });
  if (pairs.empty()) return false;
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  std::vector<uint8_t> role(nt, 0);  // 1: front of a pair, 2: back
  for (const auto& [f, b] : pairs)
    if (role[f] == 0 && role[b] == 0) role[f] = 1, role[b] = 2;

  // Vertices and wedges the back triangles use, and whether anything else uses those wedges.
  std::vector<uint8_t> split(nv, 0), wedge_use(wedge_vertex_.size(), 0);  // bit 0: a back corner, bit 1: another
  for (size_t t = 0; t < nt; ++t)
    for (int c = 0; c < 3; ++c) {
      if (role[t] == 2) split[tri_v_[3 * t + c]] = 1;
      wedge_use[tri_[3 * t + c]] |= role[t] == 2 ? 1 : 2;
    }
  std::vector<uint32_t> renum(nv);
  uint32_t next = 0;
  for (size_t v = 0; v < nv; ++v) renum[v] = next, next += 1 + split[v];
  has_back_.assign(next, 0);
  for (size_t v = 0; v < nv; ++v) has_back_[renum[v]] = split[v];
  std::vector<V3> pos(next);
  std::vector<Vec3> pos_orig(next);
  for (size_t v = 0; v < nv; ++v)
    for (uint32_t k = 0; k <= split[v]; ++k) pos[renum[v] + k] = pos_[v], pos_orig[renum[v] + k] = pos_orig_[v];
  pos_ = std::move(pos), pos_orig_ = std::move(pos_orig);

  // Back wedges: a wedge only back triangles use moves to the back vertex; one shared with the
  // front is copied. Each wedge group at a split vertex gets a back group (ids above every source
  // index, which are below UINT32_MAX / 2).
  const size_t nw = wedge_vertex_.size();
  std::vector<uint32_t> back_wedge(nw, UINT32_MAX);
  std::unordered_map<uint32_t, uint32_t> back_group;
  for (size_t w = 0; w < nw; ++w) wedge_vertex_[w] = renum[wedge_vertex_[w]];
  auto back_of = [&](uint32_t w) {
    if (back_wedge[w] != UINT32_MAX) return back_wedge[w];
    const uint32_t group = back_group.try_emplace(wedge_group_[w], uint32_t(UINT32_MAX / 2 + back_group.size())).first->second;
    uint32_t b = w;
    if (wedge_use[w] & 2) {
      b = uint32_t(wedge_vertex_.size());
      wedge_vertex_.push_back(wedge_vertex_[w]);
      wedge_prim_.push_back(wedge_prim_[w]);
      wedge_group_.push_back(wedge_group_[w]);
      std::array<float, kAttr> a;
      std::copy_n(&attr_[size_t(w) * kAttr], kAttr, a.begin());
      attr_.insert(attr_.end(), a.begin(), a.end());
      if (skinned_) skin_.push_back(skin_[w]);
      if (morphed_) morph_local_.push_back(morph_local_[w]);
    }
    ++wedge_vertex_[b];  // the back vertex follows the front one
    wedge_group_[b] = group;
    return back_wedge[w] = b;
  };
  for (size_t t = 0; t < nt; ++t)
    for (int c = 0; c < 3; ++c) {
      uint32_t& w = tri_[3 * t + c];
      if (role[t] == 2) w = back_of(w);
      tri_v_[3 * t + c] = wedge_vertex_[w];
    }
  for (uint8_t r : role) stats_.back_triangles += r == 2;
  return true;
}

// Whether u's triangles form one closed, consistently oriented fan on one wedge group, with the
// same wedge group on both sides of every neighbour and no fold (Classify's fast path).
bool Simplifier::ClosedFanOfOneGroup(uint32_t u) const {
  constexpr uint32_t kMax = 32;
  uint32_t src[kMax], dst[kMax], gsrc[kMax], gdst[kMax], tri[kMax];
  uint32_t n = 0, gu = UINT32_MAX;
  bool ok = true;
  ForTris(u, [&](uint32_t t) {
    if (!ok) return;
    if (n == kMax) {
      ok = false;
      return;
    }
    int k = 0;
    while (k < 3 && tri_v_[3 * size_t(t) + k] != u) ++k;
    const uint32_t a = 3 * t + (k + 1) % 3, b = 3 * t + (k + 2) % 3;
    const uint32_t g = wedge_group_[tri_[3 * size_t(t) + k]];
    if (gu == UINT32_MAX) gu = g;
    src[n] = tri_v_[a], dst[n] = tri_v_[b], tri[n] = t;
    gsrc[n] = wedge_group_[tri_[a]], gdst[n] = wedge_group_[tri_[b]];
    ok = g == gu && src[n] != u && dst[n] != u && src[n] != dst[n];
    ++n;
  });
  if (!ok || n < 3) return false;
  // Walk the fan: each triangle's far side leads to the first one starting there, with the same
  // wedge group on both sides of that neighbour. A walk through all n triangles, each once, back
  // to the start is a single closed cycle: every neighbour once on each side (a neighbour twice on
  // one side leaves a triangle the first match never reaches).
  uint32_t at = 0, visited = 1;
  for (uint32_t step = 1; step < n; ++step) {
    uint32_t next = 0;
    while (next < n && src[next] != dst[at]) ++next;
    if (next == n || (visited >> next & 1) || gsrc[next] != gdst[at] || IsFold(tri[at], tri[next])) return false;
    visited |= 1u << next;
    at = next;
  }
  return dst[at] == src[0] && gdst[at] == gsrc[0] && !IsFold(tri[at], tri[0]);
}

// Edge topology around u: neighbours with their triangle counts and wedges at both ends; then
// u's kind and initial quadric.
void Simplifier::Classify(uint32_t u) {
  if (vcount_[u] > kMaxValence) {  // see kMaxValence: its plane quadric only
    kind_[u] = kHub;
    InitialQuadric(u, false, [](uint32_t) { return false; }, {});
    return;
  }
  // Most vertices of a mesh are interior, on one wedge group: a closed fan found by one walk is
  // free with no border planes, exactly what the general classification below concludes for it.
  if (ClosedFanOfOneGroup(u)) {
    kind_[u] = kFree;
    plain_[u] = 1;
    InitialQuadric(u, false, [](uint32_t) { return false; }, {});
    return;
  }
  struct Nb {
    uint32_t v, count, wu0, wu1, wv0, wv1, t0, t1;
  };
  thread_local std::vector<Nb> nbs;
  thread_local std::vector<uint32_t> local, parent;
  nbs.clear();
  local.clear();
  ForTris(u, [&](uint32_t t) { local.push_back(t); });
  if (local.empty()) return;
  parent.resize(local.size());
  for (size_t i = 0; i < local.size(); ++i) parent[i] = uint32_t(i);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  thread_local std::vector<uint32_t> wedges;
  wedges.clear();
  for (size_t i = 0; i < local.size(); ++i) {
    const uint32_t t = local[i];
    const uint32_t wu = wedge_group_[WedgeAt(t, u)];
    if (std::find(wedges.begin(), wedges.end(), wu) == wedges.end()) wedges.push_back(wu);
    for (int c = 0; c < 3; ++c) {
      const uint32_t w = wedge_group_[tri_[3 * t + c]], v = tri_v_[3 * t + c];
      if (v == u) continue;
      auto it = std::find_if(nbs.begin(), nbs.end(), [&](const Nb& n) { return n.v == v; });
      if (it == nbs.end()) {
        nbs.push_back({v, 1, wu, 0, w, 0, uint32_t(i), 0});
      } else {
        if (it->count == 1) it->wu1 = wu, it->wv1 = w, it->t1 = uint32_t(i);
        ++it->count;
        parent[find(uint32_t(i))] = find(it->t0);
      }
    }
  }
  // useam: seam edges across which u's own wedge changes; seam: all seam edges at u (also
  // those where only the far end changes, as where a seam or crease ends at u).
  int border = 0, useam = 0, seam = 0, components = 0;
  bool nonmanifold = false, stacked = false;
  auto third = [&](uint32_t t, uint32_t v) {  // t's corner other than u and v
    const uint32_t* c = &tri_v_[3 * size_t(t)];
    return c[0] != u && c[0] != v ? c[0] : c[1] != u && c[1] != v ? c[1] : c[2];
  };
  for (const Nb& n : nbs) {
    if (n.count == 1) ++border;
    if (n.count > 2) nonmanifold = true;
    if (n.count == 2 && third(local[n.t0], n.v) == third(local[n.t1], n.v)) stacked = true;
    if (n.count == 2 && n.wu0 != n.wu1) ++useam;
    if (n.count == 2 && (n.wu0 != n.wu1 || n.wv0 != n.wv1)) ++seam;
  }
  for (size_t i = 0; i < local.size(); ++i) components += find(uint32_t(i)) == i;
  stacked_[u] = nonmanifold || stacked;
  Kind k = kLocked;
  if (!nonmanifold && components == 1) {
    // One wedge group and no border: free, also where seam edges end at u (the far end splits,
    // u's own wedge does not: a seam's tip, every ring vertex around a UV sphere's pole). u's
    // moves keep its one wedge; the pairs along those edges are what Evaluate refuses (u cannot
    // land on a vertex whose wedges it faces two of; the far end moves only along its seam).
    if (wedges.size() == 1 && border == 0) k = kFree;
    else if (wedges.size() == 1 && border == 2 && seam == 0 && !opt_.lock_border) k = kBorder;
    else if (wedges.size() == 2 && border == 0 && useam == 2 && seam == 2) k = kSeam;
  }
  kind_[u] = k;
  thread_local std::vector<Fold> folds;
  folds.clear();
  for (const Nb& n : nbs)
    if (n.count == 2 && IsFold(local[n.t0], local[n.t1])) {
      const std::array<double, 5>&p0 = tri_plane_[local[n.t0]], &p1 = tri_plane_[local[n.t1]];
      folds.push_back({n.v, V3{p0[0] - p1[0], p0[1] - p1[1], p0[2] - p1[2]}});
    }
  InitialQuadric(
      u, border > 0,
      [&](uint32_t v) {
        const auto it = std::find_if(nbs.begin(), nbs.end(), [&](const Nb& n) { return n.v == v; });
        return it != nbs.end() && it->count == 1;
      },
      folds);
}

// Plane quadrics of u's triangles, plus perpendicular planes along u's border edges (those to
// the neighbours `border` names: edges of exactly one triangle; none unless `any_border`) and
// along its fold edges (`folds`, see IsFold).
template <typename Border>
void Simplifier::InitialQuadric(uint32_t u, bool any_border, Border border, const std::vector<Fold>& folds) {
  Quadric& q = quadric_[u];
  auto constrain = [&](uint32_t v, const V3& dir) {  // a plane through u and its edge to v, normal to dir
    const V3 edge = Sub(pos_[v], pos_[u]);
    V3 m = Cross(edge, dir);
    const double ml = Len(m);
    if (!(ml > 0)) return;
    for (double& x : m) x /= ml;
    const double weight = opt_.boundary_weight * Dot(edge, edge);
    q.AddPlane(m[0], m[1], m[2], -Dot(m, pos_[u]), weight);
    q.w += weight;
  };
  for (const Fold& f : folds) constrain(f.v, f.dir);
  ForTris(u, [&](uint32_t t) {
    const std::array<double, 5>& plane = tri_plane_[t];
    const double l = plane[4];
    if (!(l > 0)) return;
    const V3 n{plane[0], plane[1], plane[2]};
    const double area = 0.5 * l;
    q.AddPlane(n[0], n[1], n[2], plane[3], area);
    q.w += area;
    // Sides of this triangle at u that are open borders get a constraint plane.
    for (int c = 0; c < 3 && any_border; ++c) {
      const uint32_t v = tri_v_[3 * t + c];
      // Open borders only: seams are not geometric boundaries, and their vertices already move
      // only along the seam (planes there made seams 20x stiffer than the surface for nothing).
      if (v == u || !border(v)) continue;
      constrain(v, n);
    }
  });
}

bool Simplifier::FindEdge(uint32_t u, uint32_t v, EdgeInfo* e) const {
  e->count = 0;
  bool ok = true;
  ForTris(u, [&](uint32_t t) {
    for (int c = 0; c < 3; ++c)
      if (tri_v_[3 * t + c] == v) {
        if (e->count < 2) e->tris[e->count] = t;
        else ok = false;
        ++e->count;
      }
  });
  if (!ok || e->count == 0) return false;
  e->border = e->count == 1;
  e->seam = e->count == 2 && (wedge_group_[WedgeAt(e->tris[0], u)] != wedge_group_[WedgeAt(e->tris[1], u)] ||
                              wedge_group_[WedgeAt(e->tris[0], v)] != wedge_group_[WedgeAt(e->tris[1], v)]);
  return true;
}

double Simplifier::AttrDistance2(uint32_t w, const float* s) const {
  const float* a = &attr_[size_t(w) * kAttr];
  const auto& wt = weights_[wedge_prim_[w]];
  double d = 0;
  for (int c = 0; c < kAttr; ++c) d += wt[c] * double(s[c] - a[c]) * double(s[c] - a[c]);
  return d;
}

Candidate Simplifier::Evaluate(uint32_t u, uint32_t v, EdgeInfo* edge) const {
  Candidate best;
  if (!alive_[u] || !alive_[v]) return best;
  // The union of both fans, gathered once: every quantity below reads this list only.
  struct FanTri {
    uint32_t tri, vtx[3], wedge[3];
    const V3* pos[3];
    bool edge;   // holds both u and v (removed by the collapse)
    uint8_t of;  // 1: around u, 2: around v, 3: both
  };
  thread_local std::vector<FanTri> fan;
  fan.clear();
  FanTri* edge_tri[2] = {nullptr, nullptr};
  int edge_count = 0;
  auto gather = [&](uint32_t x, uint32_t other, uint8_t of) {
    ForTris(x, [&](uint32_t tr) {
      FanTri f;
      f.tri = tr;
      f.edge = false;
      for (int c = 0; c < 3; ++c) {
        f.wedge[c] = tri_[3 * tr + c];
        f.vtx[c] = tri_v_[3 * tr + c];
        f.pos[c] = &pos_[f.vtx[c]];
        f.edge |= f.vtx[c] == other;
      }
      if (f.edge && of == 2) return;  // already gathered from u
      f.of = f.edge ? 3 : of;
      fan.push_back(f);
    });
  };
  // Ask for both fans' triangles before walking them (they are scattered over the arrays).
  for (uint32_t x : {u, v}) {
    const uint32_t* list = List(x);
    for (uint32_t i = 0; i < vcount_[x]; ++i) {
      __builtin_prefetch(&tri_v_[3 * size_t(list[i])]);
      __builtin_prefetch(&tri_[3 * size_t(list[i])]);
    }
  }
  gather(u, v, 1);
  gather(v, u, 2);
  for (const FanTri& f : fan)
    for (const V3* q : f.pos) __builtin_prefetch(q);
  for (FanTri& f : fan)
    if (f.edge) {
      if (edge_count < 2) edge_tri[edge_count] = &f;
      ++edge_count;
    }
  if (edge_count == 0 || edge_count > 2) return best;  // no edge any more, or non-manifold
  auto wedge_of = [](const FanTri& f, uint32_t x) {
    for (int c = 0; c < 3; ++c)
      if (f.vtx[c] == x) return f.wedge[c];
    return UINT32_MAX;
  };
  EdgeInfo e;
  e.count = edge_count;
  e.tris[0] = edge_tri[0]->tri;
  if (edge_count == 2) e.tris[1] = edge_tri[1]->tri;
  e.border = edge_count == 1;
  // Whether the edge is a seam only matters to a seam vertex (CanMove).
  e.seam = edge_count == 2 && (kind_[u] == kSeam || kind_[v] == kSeam) &&
           (wedge_group_[wedge_of(*edge_tri[0], u)] != wedge_group_[wedge_of(*edge_tri[1], u)] ||
            wedge_group_[wedge_of(*edge_tri[0], v)] != wedge_group_[wedge_of(*edge_tri[1], v)]);
  if (edge) *edge = e;
  const bool mu = CanMove(u, e), mv = CanMove(v, e);
  if (!mu && !mv) return best;
  // Wedge pairs across the edge (one per edge triangle, deduplicated).
  uint32_t wu[2], wv[2];
  int pairs = 0;
  for (int i = 0; i < edge_count; ++i) {
    const uint32_t a = wedge_of(*edge_tri[i], u), b = wedge_of(*edge_tri[i], v);
    if (pairs == 1 && wu[0] == a && wv[0] == b) continue;
    wu[pairs] = a, wv[pairs] = b, ++pairs;
  }
  const bool split_u = pairs == 2 && wu[0] == wu[1];  // one u wedge faces two v wedges
  const bool split_v = pairs == 2 && wv[0] == wv[1];
  Quadric q = quadric_[u];
  q += quadric_[v];
  const double w = std::max(q.w, 1e-30);

  // Volume of the merged neighbourhood (Lindstrom-Turk): the tetrahedra the new fan spans with
  // the origin hold g . p; the two old fans held v0. Used to place free pairs on g . p = v0 and,
  // for every placement, to charge the volume it changes.
  V3 g{0, 0, 0};
  double v0 = 0, fan_area = 1e-300;
  for (const FanTri& f : fan) {
    const V3 &p0 = *f.pos[0], &p1 = *f.pos[1], &p2 = *f.pos[2];
    v0 += Dot(p0, Cross(p1, p2)) / 6;
    fan_area += 0.5 * Len(Normal(p0, p1, p2));
    if (f.edge) continue;
    for (int k = 0; k < 3; ++k) {
      if (f.vtx[k] != u && f.vtx[k] != v) continue;
      const V3 gk = Cross(*f.pos[(k + 1) % 3], *f.pos[(k + 2) % 3]);
      for (int j = 0; j < 3; ++j) g[j] += gk[j] / 6;
    }
  }
  const bool weighted_u = any_weighted_ && prim_weighted_[wedge_prim_[wu[0]]];
  const bool weighted_v = any_weighted_ && prim_weighted_[wedge_prim_[wv[0]]];
  // Skinning: a collapse joining vertices of different influences makes a triangle span the
  // difference, which a bent joint turns into displacement of about |weights apart| x edge
  // length x the bend's angle (in radians). Charged for a bend of one radian, x area like the
  // quadric, the same for every placement (it does not choose one, only the order).
  const double skin = skinned_ ? opt_.skin_weight * fan_area * SkinDistance2(wu[0], wv[0]) * [&] {
    const V3 d = Sub(pos_[v], pos_[u]);
    return Dot(d, d);
  }() : 0.0;
  // Morph targets: a collapse joining vertices that a target moves apart differently makes the
  // morphed LOD lose that difference (a blend shape's bulge, a mouth corner): charged for the
  // worst target at full weight, x area like the quadric. Also the same for every placement.
  const double morph = morphed_ ? opt_.morph_weight * fan_area * MorphDistance2(wu[0], wv[0]) : 0.0;

  // Attribute error: the attribute the simplified fan interpolates at a removed vertex's old
  // position, against the attribute it had (zero wherever the attribute is linear, as a planar
  // UV mapping is; this measures texture distortion, not edge length).
  auto attr_of = [&](int mode, const V3& p) {
    double attr = 0;
    if ((mode != 1 && weighted_u) || (mode != 0 && weighted_v)) {
      const double t = mode == 0 ? 1.0 : mode == 1 ? 0.0 : [&] {
        const V3 d = Sub(pos_[v], pos_[u]);
        const double dd = Dot(d, d);
        return dd > 0 ? std::clamp(Dot(Sub(p, pos_[u]), d) / dd, 0.0, 1.0) : 0.5;
      }();
      float s[2][kAttr];
      for (int i = 0; i < pairs; ++i) {
        const float* a = &attr_[size_t(wu[i]) * kAttr];
        const float* b = &attr_[size_t(wv[i]) * kAttr];
        for (int c = 0; c < kAttr; ++c) s[i][c] = float(a[c] + t * (b[c] - a[c]));
      }
      auto new_attr = [&](uint32_t wedge) -> const float* {
        for (int i = 0; i < pairs; ++i)
          if (wedge == wu[i] || wedge == wv[i]) return s[i];
        return &attr_[size_t(wedge) * kAttr];
      };
      auto residual = [&](uint32_t x, uint8_t of) {
        const V3 X = pos_[x];
        double best_min = -std::numeric_limits<double>::infinity(), best_b[3] = {0, 0, 0};
        const FanTri* best_f = nullptr;
        for (const FanTri& f : fan) {
          if (f.edge || !(f.of & of)) continue;
          V3 P[3];
          for (int c = 0; c < 3; ++c) {
            const uint32_t y = f.vtx[c];
            P[c] = y == u || y == v ? (mode == 0 && y == v ? *f.pos[c] : mode == 1 && y == u ? *f.pos[c] : p) : *f.pos[c];
          }
          const V3 e0 = Sub(P[1], P[0]), e1 = Sub(P[2], P[0]), e2 = Sub(X, P[0]);
          const double d00 = Dot(e0, e0), d01 = Dot(e0, e1), d11 = Dot(e1, e1), d20 = Dot(e2, e0), d21 = Dot(e2, e1);
          const double den = d00 * d11 - d01 * d01;
          if (!(den > 0)) continue;
          const double b1 = (d11 * d20 - d01 * d21) / den, b2 = (d00 * d21 - d01 * d20) / den, b0 = 1 - b1 - b2;
          const double m = std::min({b0, b1, b2});
          if (m > best_min) best_min = m, best_f = &f, best_b[0] = b0, best_b[1] = b1, best_b[2] = b2;
        }
        if (!best_f) return;
        double sum = 0;
        for (double& b : best_b) sum += b = std::max(b, 0.0);
        if (!(sum > 0)) return;
        float interp[kAttr] = {};
        for (int c = 0; c < 3; ++c) {
          const float* a = new_attr(best_f->wedge[c]);
          for (int k = 0; k < kAttr; ++k) interp[k] += float(best_b[c] / sum) * a[k];
        }
        attr += AttrDistance2(wedge_of(*best_f, x), interp);
      };
      if (mode != 1 && weighted_u) residual(u, 1);
      if (mode != 0 && weighted_v) residual(v, 2);
    }
    return attr;
  };
  // The placements, in the order ties go: u -> v, v -> u, then (free pairs) a new position.
  // Garland-Heckbert's area-weighted quadric (area x distance^2), the attribute residuals
  // scaled by the same area, and the volume change as volume^2 / area (also area x distance^2).
  struct Option {
    int mode;
    V3 p;
    double geo, vol, base;
  };
  Option opts[3];
  int n = 0;
  auto add = [&](int mode, const V3& p) {
    const double dv = Dot(g, p) - v0;
    Option& o = opts[n++];
    o.mode = mode, o.p = p, o.geo = q.Eval(p), o.vol = opt_.volume_weight * dv * dv / fan_area;
    o.base = o.geo + o.vol;  // at most the full cost (its attribute term is >= 0; rounding is monotone)
  };
  auto full = [&](const Option& o) { return o.geo + attr_of(o.mode, o.p) * fan_area + o.vol; };
  if (mu && !split_u) add(0, pos_[v]);
  if (mv && !split_v) add(1, pos_[u]);
  // Optimal placement only between free vertices: border and seam vertices stay original
  // vertices (they slide to a neighbour along their border or seam), so outlines and UV seams
  // keep their exact geometry on both sides.
  if (mu && mv && kind_[u] == kFree && kind_[v] == kFree && !split_u && !split_v) {
    V3 p;
    const V3 mid{0.5 * (pos_[u][0] + pos_[v][0]), 0.5 * (pos_[u][1] + pos_[v][1]), 0.5 * (pos_[u][2] + pos_[v][2])};
    const V3 d = Sub(pos_[v], pos_[u]);
    const bool ok = q.ConstrainedOptimum(g, v0, &p) || q.Optimum(&p);
    if (ok && Dot(Sub(p, mid), Sub(p, mid)) <= 4.0 * Dot(d, d)) add(2, p);
    else add(2, mid);  // singular: endpoints were already considered above
  }
  // A new position must beat the kept endpoints clearly: exact original positions survive
  // rounding (corners stay corners) and ties do not move vertices. It usually wins, so with
  // attributes it is costed first: when it beats the endpoints' costs without their attribute
  // residuals it is the answer, and those residuals (half the work) are never computed. Any
  // placement whose cost without residuals already misses the bar is skipped. Same choice, same
  // bits as costing every placement in order.
  auto bar_after = [](double cost, int mode) { return mode == 2 ? cost * (1 - 1e-6) - 1e-30 : cost; };
  double probe = -1;
  if (n > 1 && opts[n - 1].mode == 2 && (weighted_u || weighted_v)) {
    const Option& o = opts[n - 1];
    probe = full(o);
    double lo = opts[0].base;
    for (int k = 1; k < n - 1; ++k) lo = std::min(lo, opts[k].base);
    if (probe < bar_after(lo, 2)) return {probe + skin + morph, std::sqrt(o.geo / w), 2, o.p};
  }
  for (int k = 0; k < n; ++k) {
    const Option& o = opts[k];
    const double bar = bar_after(best.cost, o.mode);
    if (o.base >= bar) continue;  // its full cost cannot be below the bar either
    const double cost = k == n - 1 && probe >= 0 ? probe : full(o);
    if (cost < bar) best = {cost, std::sqrt(o.geo / w), o.mode, o.p};
  }
  if (best.mode >= 0) best.cost += skin + morph;
  return best;
}

// max over targets of |displacement of a - displacement of b|^2, in the simplifier's units
// (positions / scale_). Primitives of one morph set share its targets; across sets (or against
// a primitive without targets) each set's targets move on their own, against no displacement.
double Simplifier::MorphDistance2(uint32_t a, uint32_t b) const {
  const Primitive &pa = in_[wedge_prim_[a]], &pb = in_[wedge_prim_[b]];
  const uint32_t la = morph_local_[a], lb = morph_local_[b];
  auto d2 = [](const Vec3& x, const Vec3& y) {
    double s = 0;
    for (int k = 0; k < 3; ++k) s += (double(x[k]) - y[k]) * (double(x[k]) - y[k]);
    return s;
  };
  double worst = 0;
  if (!pa.targets.empty() && pa.morph_set == pb.morph_set && pa.targets.size() == pb.targets.size()) {
    for (size_t t = 0; t < pa.targets.size(); ++t) worst = std::max(worst, d2(pa.targets[t].positions[la], pb.targets[t].positions[lb]));
  } else {
    const Vec3 zero = {0, 0, 0};
    for (const MorphTarget& t : pa.targets) worst = std::max(worst, d2(t.positions[la], zero));
    for (const MorphTarget& t : pb.targets) worst = std::max(worst, d2(t.positions[lb], zero));
  }
  return worst / (scale_ * scale_);
}

double Simplifier::SkinDistance2(uint32_t a, uint32_t b) const {
  const WedgeSkin &x = skin_[a], &y = skin_[b];
  double d = 0;
  for (int i = 0; i < 4; ++i) {
    double wy = 0;
    for (int j = 0; j < 4; ++j)
      if (y.weight[j] > 0 && y.joint[j] == x.joint[i]) wy = y.weight[j];
    if (x.weight[i] > 0) d += (x.weight[i] - wy) * (x.weight[i] - wy);
  }
  for (int j = 0; j < 4; ++j) {
    if (!(y.weight[j] > 0)) continue;
    bool shared = false;
    for (int i = 0; i < 4; ++i) shared |= x.weight[i] > 0 && x.joint[i] == y.joint[j];
    if (!shared) d += double(y.weight[j]) * y.weight[j];
  }
  return d;
}

// Would moving a (and b, when move_b) to p keep the neighbourhood manifold, unflipped and
// free of duplicates?
bool Simplifier::Valid(Lane& lane, uint32_t a, uint32_t b, const V3& p, bool move_b, const EdgeInfo& e) {
  // Link condition: the common neighbours of a and b are exactly the apexes of the edge's triangles.
  std::vector<uint32_t>& mark = lane.mark;
  const uint32_t ea = ++lane.epoch, eb = ++lane.epoch;
  ForTris(a, [&](uint32_t t) {
    for (int c = 0; c < 3; ++c) mark[tri_v_[3 * t + c]] = ea;
  });
  int common = 0;
  ForTris(b, [&](uint32_t t) {
    for (int c = 0; c < 3; ++c) {
      const uint32_t x = tri_v_[3 * t + c];
      if (x != a && x != b && mark[x] == ea) mark[x] = eb, ++common;
    }
  });
  if (common != e.count) return false;
  auto on_edge = [&](uint32_t t) { return t == e.tris[0] || (e.count == 2 && t == e.tris[1]); };
  // Orientation and degeneracy of every triangle that changes shape.
  bool ok = true;
  auto check = [&](uint32_t x) {
    ForTris(x, [&](uint32_t t) {
      if (!ok || on_edge(t)) return;
      // Both normals from one read of the corners: as is, and with x at p.
      const uint32_t* tv = &tri_v_[3 * size_t(t)];
      const V3 &q0 = pos_[tv[0]], &q1 = pos_[tv[1]], &q2 = pos_[tv[2]];
      const V3 n0 = Normal(q0, q1, q2);
      const V3 n1 = Normal(tv[0] == x ? p : q0, tv[1] == x ? p : q1, tv[2] == x ? p : q2);
      const double l0 = Len(n0), l1 = Len(n1);
      if (!(l1 > 1e-12 * std::max(l0, 1e-12)) || Dot(n0, n1) < 0.2 * l0 * l1) ok = false;
    });
  };
  check(a);
  if (move_b && ok) check(b);
  if (!ok) return false;
  // No duplicate triangle: a triangle (a, x, y) must not meet an existing (b, x, y). x and y
  // would be common neighbours of a and b, which the link condition has just shown to be the
  // edge's apexes: only an edge with two apexes c, d can make one, from (a, c, d) and (b, c, d).
  if (e.count == 2) {
    uint32_t apex[2];
    for (int i = 0; i < 2; ++i)
      for (int c = 0; c < 3; ++c) {
        const uint32_t x = tri_v_[3 * e.tris[i] + c];
        if (x != a && x != b) apex[i] = x;
      }
    auto spans_apexes = [&](uint32_t x) {
      bool found = false;
      ForTris(x, [&](uint32_t t) {
        if (found || on_edge(t)) return;
        int hit = 0;
        for (int c = 0; c < 3; ++c) hit += tri_v_[3 * t + c] == apex[0] || tri_v_[3 * t + c] == apex[1];
        found = hit == 2;
      });
      return found;
    };
    if (spans_apexes(a) && spans_apexes(b)) return false;
  }
  return true;
}

void Simplifier::Collapse(Lane& lane, uint32_t u, uint32_t v, const Candidate& c, const EdgeInfo& e) {
  // a disappears into b.
  const uint32_t a = c.mode == 1 ? v : u, b = c.mode == 1 ? u : v;
  Lane::Undo* undo = nullptr;
  if (lane.undoable) {
    undo = &lane.undo.emplace_back();
    undo->a = a, undo->b = b, undo->count = e.count, undo->tris[0] = e.tris[0], undo->tris[1] = e.tris[1];
    undo->vcount_a = vcount_[a], undo->vcount_b = vcount_[b], undo->vstart_b = vstart_[b];
    undo->pos_b = pos_[b], undo->quadric_b = quadric_[b], undo->moved_b = moved_[b];
    undo->max_error = lane.max_error, undo->attrs = 0, undo->corners = lane.corners.size();
  }
  // Wedge pairs and the interpolation parameter from a to b.
  double t = 1;
  if (c.mode == 2) {
    const V3 d = Sub(pos_[b], pos_[a]);
    const double dd = Dot(d, d);
    t = dd > 0 ? std::clamp(Dot(Sub(c.p, pos_[a]), d) / dd, 0.0, 1.0) : 0.5;
  }
  uint32_t wa[2], wb[2];
  for (int i = 0; i < e.count; ++i) wa[i] = WedgeAt(e.tris[i], a), wb[i] = WedgeAt(e.tris[i], b);
  if (c.mode == 2) {
    for (int i = 0; i < e.count; ++i) {
      if (i == 1 && wa[1] == wa[0] && wb[1] == wb[0]) break;
      float* x = &attr_[size_t(wa[i]) * kAttr];
      float* y = &attr_[size_t(wb[i]) * kAttr];
      if (undo) {
        undo->wb[undo->attrs] = wb[i];
        std::memcpy(undo->attr[undo->attrs++], y, sizeof(float) * kAttr);
      }
      for (int k = 0; k < kAttr; ++k) y[k] = float(x[k] + t * (y[k] - x[k]));
      for (int slot : {kNormal, kTangent}) {
        if (slot == kTangent && !any_tangents_) break;
        const double l = std::sqrt(double(y[slot]) * y[slot] + double(y[slot + 1]) * y[slot + 1] + double(y[slot + 2]) * y[slot + 2]);
        if (l > 0)
          for (int k = 0; k < 3; ++k) y[slot + k] = float(y[slot + k] / l);
      }
    }
  }
  for (int i = 0; i < e.count; ++i) tri_alive_[e.tris[i]] = 0;
  // Re-point a's corners.
  ForTris(a, [&](uint32_t tr) {
    for (int k = 0; k < 3; ++k) {
      uint32_t& w = tri_[3 * tr + k];
      if (tri_v_[3 * tr + k] != a) continue;
      if (undo) lane.corners.push_back(3 * tr + k), lane.corners.push_back(w);
      tri_v_[3 * tr + k] = b;
      if (w == wa[0]) w = wb[0];
      else if (e.count == 2 && w == wa[1]) w = wb[1];
      else wedge_vertex_[w] = b;  // a normal-crease sector away from the edge keeps its own normal
    }
  });
  if (c.mode == 2) {
    pos_[b] = c.p;
    moved_[b] = 1;
  }
  quadric_[b] += quadric_[a];
  alive_[a] = 0;
  ++version_[a];  // its entries are stale
  ++version_[b];
  // b's triangle list: its own and a's survivors.
  // Gathered first: appending to the arena while iterating a list inside it would read freed
  // memory when the arena grows.
  thread_local std::vector<uint32_t> merged;
  merged.clear();
  ForTris(b, [&](uint32_t tr) { merged.push_back(tr); });
  ForTris(a, [&](uint32_t tr) { merged.push_back(tr); });
  std::vector<uint32_t>& arena = arenas_[lane.arena];
  const size_t start = arena.size();
  arena.insert(arena.end(), merged.begin(), merged.end());
  vstart_[b] = (uint64_t(lane.arena) << kArenaShift) | start;
  vcount_[b] = uint32_t(merged.size());
  vcount_[a] = 0;
}

void Simplifier::Apply(Lane& lane, uint32_t u, uint32_t v, const Candidate& c, const EdgeInfo& e) {
  Collapse(lane, u, v, c, e);
  lane.removed += size_t(e.count);
  lane.max_error = std::max(lane.max_error, c.error);
  ++lane.stats.collapses;
}

void Simplifier::Undo(Lane& lane) {
  const Lane::Undo& r = lane.undo.back();
  for (int i = 0; i < r.attrs; ++i) std::memcpy(&attr_[size_t(r.wb[i]) * kAttr], r.attr[i], sizeof(float) * kAttr);
  for (size_t i = r.corners; i < lane.corners.size(); i += 2) {
    const uint32_t corner = lane.corners[i], w = lane.corners[i + 1];
    tri_[corner] = w;
    tri_v_[corner] = r.a;
    wedge_vertex_[w] = r.a;
  }
  for (int i = 0; i < r.count; ++i) tri_alive_[r.tris[i]] = 1;
  pos_[r.b] = r.pos_b, moved_[r.b] = r.moved_b, quadric_[r.b] = r.quadric_b;
  alive_[r.a] = 1;
  --version_[r.a], --version_[r.b];
  vstart_[r.b] = r.vstart_b, vcount_[r.b] = r.vcount_b, vcount_[r.a] = r.vcount_a;
  lane.removed -= size_t(r.count);
  lane.max_error = r.max_error;
  --lane.stats.collapses;
  lane.corners.resize(r.corners);
  lane.undo.pop_back();
}

// Lazy evaluation: a pair enters the heap at a cheap lower bound of its cost (the summed
// quadric's minimum; the attribute and volume terms are >= 0) and is fully evaluated only when it
// reaches the top, where it is collapsed if it still is the cheapest or re-queued at its true cost.
double Simplifier::LowerBound(uint32_t u, uint32_t v) const {
  Quadric q = quadric_[u];
  q += quadric_[v];
  V3 p;
  if (q.Optimum(&p)) return q.Eval(p);
  const V3 mid{0.5 * (pos_[u][0] + pos_[v][0]), 0.5 * (pos_[u][1] + pos_[v][1]), 0.5 * (pos_[u][2] + pos_[v][2])};
  return std::min({q.Eval(pos_[u]), q.Eval(pos_[v]), q.Eval(mid)});
}

void Simplifier::Push(Lane& lane, uint32_t u, uint32_t v) {
  if (u > v) std::swap(u, v);
  if (!alive_[u] || !alive_[v] || !Pairable(u, v) || !Owns(lane, u) || !Owns(lane, v)) return;
  HeapPush(lane, LowerBound(u, v), u, v);
}

void Simplifier::PushEdgesOf(Lane& lane, uint32_t x, uint32_t skip) {
  std::vector<uint32_t>& mark = lane.mark;
  const uint32_t ep = ++lane.epoch;
  mark[x] = ep;
  if (skip != UINT32_MAX) mark[skip] = ep;
  thread_local std::vector<uint32_t> nbs;
  nbs.clear();
  ForTris(x, [&](uint32_t t) {
    for (int c = 0; c < 3; ++c) {
      const uint32_t y = tri_v_[3 * t + c];
      if (mark[y] != ep) mark[y] = ep, nbs.push_back(y);
    }
  });
  // The neighbours' quadrics are scattered: ask for all of them before the first is needed.
  for (uint32_t y : nbs) {
    __builtin_prefetch(&version_[y]);
    const char* q = reinterpret_cast<const char*>(&quadric_[y]);
    __builtin_prefetch(q);
    __builtin_prefetch(q + sizeof(Quadric) - 1);
  }
  for (uint32_t y : nbs) Push(lane, x, y);
}

void Simplifier::Emit(size_t target, Lod* lod) const {
  lod->target_triangles = target;
  lod->triangles = alive_tris_;
  lod->error = max_error_ * scale_;
  lod->primitives.resize(in_.size());
  std::vector<uint32_t> remap(wedge_vertex_.size(), UINT32_MAX);
  std::vector<std::vector<uint32_t>> order(in_.size());
  for (size_t p = 0; p < in_.size(); ++p) {
    Primitive& o = lod->primitives[p];
    o.name = in_[p].name;
    o.material = in_[p].material;
    o.positions.clear(), o.normals.clear(), o.uv0.clear(), o.uv1.clear(), o.colors.clear(), o.tangents.clear(), o.indices.clear();
  }
  const size_t nt = tri_.size() / 3;
  for (size_t t = 0; t < nt; ++t) {
    if (!tri_alive_[t]) continue;
    for (int c = 0; c < 3; ++c) {
      const uint32_t w = tri_[3 * t + c];
      const uint32_t p = wedge_prim_[w];
      Primitive& o = lod->primitives[p];
      if (remap[w] == UINT32_MAX) {
        remap[w] = uint32_t(o.positions.size());
        const uint32_t v = wedge_vertex_[w];
        Vec3 q = pos_orig_[v];
        if (moved_[v])
          for (int k = 0; k < 3; ++k) q[k] = float(origin_[k] + scale_ * pos_[v][k]);
        o.positions.push_back(q);
        const float* a = &attr_[size_t(w) * kAttr];
        if (prim_has_normals_[p]) o.normals.push_back({a[kNormal], a[kNormal + 1], a[kNormal + 2]});
        if (prim_has_uv_[p]) o.uv0.push_back({a[kUv], a[kUv + 1]});
        if (prim_has_colors_[p]) o.colors.push_back({a[kColor], a[kColor + 1], a[kColor + 2], a[kColor + 3]});
        if (prim_has_uv1_[p]) o.uv1.push_back({a[kUv1], a[kUv1 + 1]});
        if (prim_has_tangents_[p])
          o.tangents.push_back(OrthonormalTangent(o.normals.back(), {a[kTangent], a[kTangent + 1], a[kTangent + 2], a[kTangent + 3]}));
      }
      o.indices.push_back(remap[w]);
    }
  }
  lod->vertices = 0;
  for (const Primitive& o : lod->primitives) lod->vertices += o.positions.size();
}

Popped Simplifier::Step(Lane& lane, size_t* removed) {
  const HeapEntry h = lane.queue.Pop();
  const float popped_cost = h.cost;
  __builtin_prefetch(&memo_[h.u]);  // needed if live: overlaps the version checks' misses
  if (!Live(h)) {
    ++lane.stats.stale_pops;
    return Popped::kNothing;
  }
  if (h.v == kPartEntry) {
    Candidate c;
    c.mode = 3, c.cost = h.cost, c.error = part_error_[h.u];
    // A part holding more than half of the live triangles stays (a removal never takes away more
    // than half of what is left: the LOD would land far below its target, the model gone but for
    // what was costlier to remove, as a house's ground plate), and no error bound is hit. Its
    // entry is dropped: a compact part's removal comes up only near its floor, so it would not
    // come down to half later. (Counted here: each part's entry comes up once.)
    if (2 * PartTriangles(h.u) > alive_tris_) return Popped::kNothing;
    if (opt_.max_error >= 0 && c.error * scale_ > opt_.max_error) return Popped::kStop;
    *removed = RemovePart(h.u);
    lane.removed += *removed;
    lane.max_error = std::max(lane.max_error, c.error);
    ++lane.stats.parts_removed;
    if (lane.logging) lane.done.push_back({h.u, kPartEntry, c, EdgeInfo{}});
    return Popped::kCollapsed;
  }
  EdgeInfo e;
  Candidate c;
  // A re-queued pair whose neighbourhood no collapse has changed since keeps its evaluation.
  Evaluation& memo = memo_[h.u];
  if (memo.v == h.v && memo.clock >= clock_base_ && memo.clock >= changed_[h.u] && memo.clock >= changed_[h.v]) {
    c = memo.c, e = memo.e;
    ++lane.stats.reused;
  } else {
    c = Evaluate(h.u, h.v, &e);
  }
  if (c.mode < 0) return Popped::kNothing;
  // Costlier than its key (a lower bound, or its neighbourhood changed since): re-queue at the
  // true cost (float keys: 1e-5 slack).
  if (c.cost > double(popped_cost) * (1 + 1e-5) + 1e-30) {
    ++lane.stats.requeued;
    memo = {h.v, lane.clock, c, e};
    HeapPush(lane, c.cost, h.u, h.v);
    return Popped::kNothing;
  }
  if (opt_.max_error >= 0 && c.error * scale_ > opt_.max_error) return Popped::kStop;
  const uint32_t a = c.mode == 1 ? h.v : h.u, b = c.mode == 1 ? h.u : h.v;
  if (!Valid(lane, a, b, c.mode == 0 ? pos_[b] : c.mode == 1 ? pos_[b] : c.p, c.mode == 2, e)) {
    Reject(h.u, h.v), Reject(h.v, h.u);
    ++lane.stats.rejected;
    return Popped::kNothing;
  }
  lane.invalidated += vcount_[a] + vcount_[b];  // roughly the entries this collapse makes stale
  Apply(lane, h.u, h.v, c, e);
  if (lane.logging) lane.done.push_back({h.u, h.v, c, e});
  *removed = uint8_t(e.count);
  PushEdgesOf(lane, b, UINT32_MAX);
  // Stale entries cost a cache-missing pop each; once they are about half the queue, drop them
  // all in one linear pass (the order of the live ones is unchanged).
  if (lane.invalidated > lane.queue.size() / 2 && lane.queue.size() > 4096) {
    lane.invalidated = 0;
    lane.queue.Filter([&](const HeapEntry& x) { return Live(x); });
  }
  // The collapse changed the neighbourhood of b and its ring (evaluations there are void);
  // neighbours whose candidates were rejected get another chance now that their ring changed.
  // (A lane stamps only its own vertices: the others are frozen or another lane's.)
  ++lane.clock;
  for (int i = 0; i < e.count; ++i)  // b and the removed triangles' apexes (one may leave b's ring)
    for (int k = 0; k < 3; ++k) {
      const uint32_t y = tri_v_[3 * e.tris[i] + k];
      if (Owns(lane, y)) changed_[y] = lane.clock;
    }
  thread_local std::vector<uint32_t> retry;
  retry.clear();
  ForTris(b, [&](uint32_t t) {
    for (int k = 0; k < 3; ++k) {
      const uint32_t y = tri_v_[3 * t + k];
      if (!Owns(lane, y)) continue;
      changed_[y] = lane.clock;
      if (y != b && blocked_[y]) retry.push_back(y);
    }
  });
  // Only the rejected pairs are keyed again (the others are still queued), each once: the
  // partner forgets it.
  for (uint32_t y : retry) {
    if (!blocked_[y]) continue;  // listed twice, or unblocked as a partner
    if (blocked_[y] == 2) {
      Unblock(y);
      PushEdgesOf(lane, y, b);
      continue;
    }
    const uint32_t partners[2] = {rejected_[2 * size_t(y)], rejected_[2 * size_t(y) + 1]};
    Unblock(y);
    for (uint32_t p : partners) {
      if (p == UINT32_MAX || p == b) continue;
      if (blocked_[p] == 1) {
        uint32_t* r = &rejected_[2 * size_t(p)];
        if (r[0] == y) r[0] = r[1], r[1] = UINT32_MAX;
        else if (r[1] == y) r[1] = UINT32_MAX;
        if (r[0] == UINT32_MAX) blocked_[p] = 0;
      }
      Push(lane, y, p);
    }
  }
  return Popped::kCollapsed;
}

// Parts. Removing a connected part is costed as collapsing it onto its principal axis (the line
// through its centroid along which its surface spreads most), in the quadric's units: the second
// moment of its area about that axis (the smaller two eigenvalues of its area's second-moment
// tensor: area x RMS distance^2 to the axis), plus the volume term for the volume it enclosed.
// A thin leg or bolt costs about area x radius^2 (its width is what a viewer loses), a sphere
// about 0.67 x area x radius^2 plus its volume, a flat card area x width^2 / 12: cheap parts go
// where the collapses left cost more, the costliest part never goes. Found on the mesh the last
// queue starts from, so a part's cost and membership do not depend on the targets (and a replay
// finds the same parts where the record says they were found).
uint32_t Simplifier::FindParts(std::vector<uint32_t>* part_of) {
  const size_t nv = pos_.size(), nt = tri_.size() / 3;
  std::vector<uint32_t> root(nv);
  for (size_t v = 0; v < nv; ++v) root[v] = uint32_t(v);
  auto find = [&](uint32_t x) {
    while (root[x] != x) x = root[x] = root[root[x]];
    return x;
  };
  auto unite = [&](uint32_t a, uint32_t b) {
    a = find(a), b = find(b);
    if (a != b) root[std::max(a, b)] = std::min(a, b);
  };
  for (size_t t = 0; t < nt; ++t)
    if (tri_alive_[t]) unite(tri_v_[3 * t], tri_v_[3 * t + 1]), unite(tri_v_[3 * t], tri_v_[3 * t + 2]);
  for (size_t v = 0; v < has_back_.size(); ++v)
    if (has_back_[v] && alive_[v] && alive_[v + 1]) unite(uint32_t(v), uint32_t(v + 1));
  std::vector<uint32_t> of(nv, UINT32_MAX), id(nv, UINT32_MAX);
  uint32_t parts = 0;
  for (size_t v = 0; v < nv; ++v) {
    if (!alive_[v]) continue;
    uint32_t& p = id[find(uint32_t(v))];
    if (p == UINT32_MAX) p = parts++;
    of[v] = p;
  }
  stats_.parts = parts;
  part_start_.assign(size_t(parts) + 1, 0);
  for (size_t v = 0; v < nv; ++v)
    if (of[v] != UINT32_MAX) ++part_start_[of[v] + 1];
  for (uint32_t p = 0; p < parts; ++p) part_start_[p + 1] += part_start_[p];
  part_verts_.resize(part_start_[parts]);
  {
    std::vector<uint32_t> fill(part_start_.begin(), part_start_.end() - 1);
    for (size_t v = 0; v < nv; ++v)
      if (of[v] != UINT32_MAX) part_verts_[fill[of[v]]++] = uint32_t(v);
  }
  part_alive_.assign(parts, 1);
  if (part_of) *part_of = std::move(of);
  return parts;
}

void Simplifier::SeedParts(Lane& lane) {
  if (opt_.record) {
    CollapseRecord found;
    found.mode = 4;
    found.triangles = alive_tris_;
    opt_.record->push_back(found);
  }
  std::vector<uint32_t> of;
  const uint32_t parts = FindParts(&of);
  if (parts < 2) return;
  const size_t nt = tri_.size() / 3;
  // Area and centroid, then about the centroid the second moment (a triangle's: area / 12 x
  // (sum of d_i d_i^T + (sum of d_i)(sum of d_i)^T), d_i its corners' offsets) and the volume.
  std::vector<double> area(parts, 0), volume(parts, 0);
  std::vector<V3> centre(parts, V3{0, 0, 0});
  std::vector<std::array<double, 6>> moment(parts, std::array<double, 6>{});
  for (size_t t = 0; t < nt; ++t) {
    if (!tri_alive_[t]) continue;
    const uint32_t p = of[tri_v_[3 * t]];
    const V3 &q0 = pos_[tri_v_[3 * t]], &q1 = pos_[tri_v_[3 * t + 1]], &q2 = pos_[tri_v_[3 * t + 2]];
    const double a = 0.5 * Len(Normal(q0, q1, q2));
    area[p] += a;
    for (int k = 0; k < 3; ++k) centre[p][k] += a * (q0[k] + q1[k] + q2[k]) / 3;
  }
  for (uint32_t p = 0; p < parts; ++p)
    for (int k = 0; k < 3; ++k) centre[p][k] = area[p] > 0 ? centre[p][k] / area[p] : pos_[part_verts_[part_start_[p]]][k];
  for (size_t t = 0; t < nt; ++t) {
    if (!tri_alive_[t]) continue;
    const uint32_t p = of[tri_v_[3 * t]];
    const V3 d0 = Sub(pos_[tri_v_[3 * t]], centre[p]), d1 = Sub(pos_[tri_v_[3 * t + 1]], centre[p]),
             d2 = Sub(pos_[tri_v_[3 * t + 2]], centre[p]);
    const double a = 0.5 * Len(Normal(d0, d1, d2)) / 12;
    const V3 sum{d0[0] + d1[0] + d2[0], d0[1] + d1[1] + d2[1], d0[2] + d1[2] + d2[2]};
    static constexpr int kI[6] = {0, 1, 2, 0, 0, 1}, kJ[6] = {0, 1, 2, 1, 2, 2};
    for (int k = 0; k < 6; ++k) {
      const int i = kI[k], j = kJ[k];
      moment[p][k] += a * (d0[i] * d0[j] + d1[i] * d1[j] + d2[i] * d2[j] + sum[i] * sum[j]);
    }
    volume[p] += Dot(d0, Cross(d1, d2)) / 6;
  }
  std::vector<double> cost(parts);
  part_error_.assign(parts, 0);
  uint32_t keep = 0;
  for (uint32_t p = 0; p < parts; ++p) {
    const std::array<double, 6>& m = moment[p];
    const double spread = std::max(0.0, m[0] + m[1] + m[2] - LargestEigenvalue(m));
    cost[p] = spread + (area[p] > 0 ? opt_.volume_weight * volume[p] * volume[p] / area[p] : 0);
    part_error_[p] = area[p] > 0 ? std::sqrt(spread / area[p]) : 0;
    if (cost[p] > cost[keep]) keep = p;
  }
  for (uint32_t p = 0; p < parts; ++p) {
    if (p == keep) continue;
    lane.queue.Push({float(cost[p]), p, kPartEntry, 0, 0});
    ++lane.stats.heap_pushes;
  }
}

size_t Simplifier::PartTriangles(uint32_t part) const {
  size_t n = 0;  // each live triangle once, at its lowest corner
  for (uint32_t i = part_start_[part]; i < part_start_[part + 1]; ++i) {
    const uint32_t v = part_verts_[i];
    if (!alive_[v]) continue;
    ForTris(v, [&](uint32_t t) { n += v == std::min({tri_v_[3 * t], tri_v_[3 * t + 1], tri_v_[3 * t + 2]}); });
  }
  return n;
}

size_t Simplifier::RemovePart(uint32_t part) {
  part_alive_[part] = 0;
  size_t removed = 0;
  for (uint32_t i = part_start_[part]; i < part_start_[part + 1]; ++i) {
    const uint32_t v = part_verts_[i];
    if (!alive_[v]) continue;
    ForTris(v, [&](uint32_t t) { tri_alive_[t] = 0, ++removed; });
    alive_[v] = 0;
    ++version_[v];
  }
  return removed;
}

void Simplifier::Seed(std::vector<Lane>& lanes) {
  // Every edge once (u < v) but those between two locked vertices or not inside one lane's region.
  auto pairs_of = [&](uint32_t u, uint8_t r, std::vector<HeapEntry>& part) {
    KeyPairsOf(u, [&](uint32_t v) { return v > u && (r == Lane::kAll || region_[v] == r); }, part);
  };
  auto infinite = [](const HeapEntry& h) { return std::isinf(h.cost); };
  if (lanes.size() == 1 && lanes[0].region == Lane::kAll) {
    std::vector<HeapEntry> initial = GatherInOrder<HeapEntry>(pos_.size(), opt_.threads, [&](size_t x, auto& part) {
      pairs_of(uint32_t(x), Lane::kAll, part);
    });
    initial.erase(std::remove_if(initial.begin(), initial.end(), infinite), initial.end());
    lanes[0].queue.Build(std::move(initial));
    return;
  }
  // One region per lane, side by side: each lane keys its own vertices' pairs, in vertex order.
  std::vector<std::vector<uint32_t>> members(lanes.size());
  for (size_t v = 0; v < pos_.size(); ++v)
    if (alive_[v] && region_[v] < lanes.size()) members[region_[v]].push_back(uint32_t(v));
  ParallelForEach(lanes.size(), opt_.threads, [&](size_t l) {
    std::vector<HeapEntry> initial;
    initial.reserve(members[l].size() * 3);
    for (uint32_t u : members[l]) pairs_of(u, uint8_t(l), initial);
    initial.erase(std::remove_if(initial.begin(), initial.end(), infinite), initial.end());
    lanes[l].queue.Build(std::move(initial));
  });
}

void Simplifier::Reseed(std::vector<Lane>& lanes, std::vector<HeapEntry>&& carried, const std::vector<uint8_t>& was_cut) {
  const bool all = lanes.size() == 1 && lanes[0].region == Lane::kAll;
  auto lane_of = [&](uint32_t u, uint32_t v) -> size_t {
    if (all) return 0;
    const uint8_t r = region_[u];
    return r < lanes.size() && region_[v] == r ? r : lanes.size();
  };
  std::vector<std::vector<HeapEntry>> parts(lanes.size());
  for (const HeapEntry& x : carried) {
    const size_t l = lane_of(x.u, x.v);
    if (l < lanes.size() && Live(x)) parts[l].push_back(x);
  }
  carried = {};
  // Every pair of the cut vertices, and of the vertices whose pairs were rejected (as a new loop
  // did before queues were carried over: a rejection next to a cut may wait for a ring change
  // that never came there), keyed afresh (once each: from the lower vertex when both qualify).
  auto again = [&](uint32_t x) { return was_cut[x] || blocked_[x]; };
  std::vector<HeapEntry> fresh = GatherInOrder<HeapEntry>(pos_.size(), opt_.threads, [&](size_t x, auto& part) {
    const uint32_t u = uint32_t(x);
    if (again(u) && alive_[u]) KeyPairsOf(u, [&](uint32_t v) { return !again(v) || v > u; }, part);
  });
  for (const HeapEntry& x : fresh) {
    const size_t l = lane_of(x.u, x.v);
    if (l < lanes.size() && !std::isinf(x.cost)) parts[l].push_back(x);
  }
  std::fill(blocked_.begin(), blocked_.end(), 0);
  std::fill(rejected_.begin(), rejected_.end(), UINT32_MAX);
  ParallelForEach(lanes.size(), opt_.threads, [&](size_t l) { lanes[l].queue.Build(std::move(parts[l])); });
}

void Simplifier::Partition(size_t slabs, size_t phase) {
  const size_t nv = pos_.size();
  const unsigned parts = ResolveThreads(opt_.threads);
  // Along the longest side of the live vertices' box; cuts at quantiles of a fine histogram of
  // the vertex coordinates (so slabs hold about equal shares), every other phase shifted by half
  // a slab so the last phase's frozen cuts are inside a region. Per-thread boxes and counts,
  // combined exactly.
  std::vector<V3> lo(parts, V3{1e300, 1e300, 1e300}), hi(parts, V3{-1e300, -1e300, -1e300});
  ParallelFor(nv, parts, [&](size_t b, size_t e, unsigned t) {
    V3 l = lo[t], h = hi[t];  // in registers: the threads' boxes share a cache line
    for (size_t v = b; v < e; ++v)
      if (alive_[v])
        for (int k = 0; k < 3; ++k) l[k] = std::min(l[k], pos_[v][k]), h[k] = std::max(h[k], pos_[v][k]);
    lo[t] = l, hi[t] = h;
  });
  for (unsigned t = 1; t < parts; ++t)
    for (int k = 0; k < 3; ++k) lo[0][k] = std::min(lo[0][k], lo[t][k]), hi[0][k] = std::max(hi[0][k], hi[t][k]);
  int axis = 0;
  for (int k = 1; k < 3; ++k)
    if (hi[0][k] - lo[0][k] > hi[0][axis] - lo[0][axis]) axis = k;
  const double low = lo[0][axis], width = std::max(hi[0][axis] - lo[0][axis], 1e-300);
  constexpr size_t kBins = 4096;
  auto bin = [&](double x) { return std::min(kBins - 1, size_t(std::max(0.0, (x - low) / width * kBins))); };
  std::vector<std::vector<size_t>> counts(parts, std::vector<size_t>(kBins, 0));
  ParallelFor(nv, parts, [&](size_t b, size_t e, unsigned t) {
    for (size_t v = b; v < e; ++v)
      if (alive_[v]) ++counts[t][bin(pos_[v][axis])];
  });
  std::vector<size_t> hist(kBins, 0);
  size_t live = 0;
  for (const auto& c : counts)
    for (size_t i = 0; i < kBins; ++i) hist[i] += c[i], live += c[i];
  std::vector<double> cuts;
  const double shift = phase % 2 ? 0.5 : 0.0;
  size_t acc = 0, next_bin = 0;
  for (size_t j = 1; j <= slabs; ++j) {
    const double f = (double(j) - shift) / double(slabs);
    if (f >= 1) break;
    while (next_bin < kBins && double(acc) < f * double(live)) acc += hist[next_bin++];
    cuts.push_back(low + width * double(next_bin) / kBins);
  }
  // A triangle's slab is its centroid's (once per live triangle); a vertex is inside a region
  // when all its triangles are.
  const size_t nt = tri_alive_.size();
  tri_slab_.resize(nt);
  ParallelFor(nt, parts, [&](size_t b, size_t e, unsigned) {
    for (size_t t = b; t < e; ++t) {
      if (!tri_alive_[t]) continue;
      const double x = (pos_[tri_v_[3 * t]][axis] + pos_[tri_v_[3 * t + 1]][axis] + pos_[tri_v_[3 * t + 2]][axis]) / 3;
      uint8_t slab = 0;  // the cuts ascend: those at or below x (what upper_bound would find)
      for (double c : cuts) slab += uint8_t(c <= x);
      tri_slab_[t] = slab;
    }
  });
  region_.resize(nv);
  ParallelFor(nv, parts, [&](size_t b, size_t e, unsigned) {
    for (size_t v = b; v < e; ++v) {
      uint8_t r = kNoRegion;  // no live triangle
      bool first = true;
      ForTris(uint32_t(v), [&](uint32_t t) {
        const uint8_t slab = tri_slab_[t];
        if (first) r = slab, first = false;
        else if (slab != r) r = kBorderRegion;
      });
      region_[v] = r;
    }
  });
  lanes_.resize(cuts.size() + 1);
}

void Simplifier::CompactLists() {
  const size_t nv = pos_.size();
  // Live triangles per vertex, then each vertex's list copied to its place, in parallel.
  std::vector<uint64_t> start(nv + 1, 0);
  ParallelFor(nv, opt_.threads, [&](size_t b, size_t e, unsigned) {
    for (size_t v = b; v < e; ++v) {
      uint32_t n = 0;
      ForTris(uint32_t(v), [&](uint32_t) { ++n; });
      start[v + 1] = n;
    }
  });
  for (size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<uint32_t> arena(start[nv]);
  arena.reserve(start[nv] * 2);
  ParallelFor(nv, opt_.threads, [&](size_t b, size_t e, unsigned) {
    for (size_t v = b; v < e; ++v) {
      uint32_t* out = arena.data() + start[v];
      ForTris(uint32_t(v), [&](uint32_t t) { *out++ = t; });
    }
  });
  for (size_t v = 0; v < nv; ++v) vstart_[v] = start[v], vcount_[v] = uint32_t(start[v + 1] - start[v]);
  arenas_.assign(1, {});
  arenas_[0] = std::move(arena);
}

void Simplifier::StartLoop(std::vector<Lane>& lanes) {
  if (memo_.empty()) memo_.assign(pos_.size(), Evaluation{});
  for (Lane& lane : lanes) lane.clock = clock_base_;
}

void Simplifier::Record(const Lane::Done& d, size_t triangles) {
  CollapseRecord rec;
  rec.u = d.u, rec.v = d.v, rec.mode = d.c.mode, rec.error = d.c.error, rec.triangles = triangles;
  for (int k = 0; k < 3; ++k) rec.p[k] = d.c.p[k];
  opt_.record->push_back(rec);
}

void Simplifier::EmitReached(bool all) {
  while (next_ < order_.size() && (all || alive_tris_ <= targets_[order_[next_]])) {
    Emit(targets_[order_[next_]], &(*out_)[order_[next_]]);
    ++next_;
  }
}

Status Simplifier::Poll() {
  if (opt_.cancelled && opt_.cancelled()) return Cancelled("simplification cancelled");
  const size_t last_target = targets_[order_.back()];
  if (opt_.progress && start_tris_ > last_target)
    opt_.progress(double(start_tris_ - std::max(alive_tris_, last_target)) / double(start_tris_ - last_target));
  return Status();
}

// A partitioned phase: the lanes collapse their regions (cuts frozen) side by side, in chunks of
// keys up to a threshold (and at most a share of what is left each); the result is defined as
// each chunk's pops merged in key order, so after a chunk the merge finds where a target was
// crossed and the lanes step back to that point, exactly, to emit it, then on to the chunk's end.
// The chunks depend on the lanes' state and the phase's end (the chunk that reaches half the
// count) only, never on the targets or the thread count, and so does the result; the phase's
// queues go on into the next loop (Reseed).
Status Simplifier::RunPartitioned(size_t slabs, size_t phase, bool* ended, bool* stopped) {
  if (phase > 0) CompactLists();
  Partition(slabs, phase);
  const size_t nl = lanes_.size();
  arenas_.resize(1 + nl);
  for (size_t l = 0; l < nl; ++l) {
    Lane& lane = lanes_[l];
    lane.region = uint8_t(l), lane.arena = uint32_t(1 + l);
    lane.queue = BucketQueue();
    if (lane.mark.size() != pos_.size()) lane.mark.assign(pos_.size(), 0);
    lane.invalidated = 0, lane.removed = 0, lane.max_error = 0, lane.stats = {};
    arenas_[1 + l].clear();
  }
  StartLoop(lanes_);
  if (phase == 0) Seed(lanes_), plain_ = {};
  else Reseed(lanes_, std::move(carried_), was_cut_);
  const size_t base_alive = alive_tris_;
  const double base_error = max_error_;
  const size_t phase_end = base_alive / 2;
  auto alive_now = [&] {
    size_t alive = base_alive;
    for (const Lane& lane : lanes_) alive -= lane.removed;
    return alive;
  };
  auto sync = [&] {
    alive_tris_ = alive_now(), max_error_ = base_error;
    for (const Lane& lane : lanes_) max_error_ = std::max(max_error_, lane.max_error);
  };
  double per_entry = 0.25;  // collapses per queued entry at or below the threshold (adapted)
  std::vector<size_t> hist;
  bool terminal = false, done = false;
  *stopped = false;
  while (!terminal && !done) {
    RETURN_IF_ERROR(Poll());
    // The threshold: keys holding about half the collapses left to the phase's end (at least
    // 2 k, at most 128 k). The targets play no part, so the chunks, and the phase's end with the
    // chunk that reaches half the count, are the same on every run whatever its targets.
    const size_t left = alive_tris_ > phase_end ? (alive_tris_ - phase_end + 1) / 2 : 0;  // collapses
    const size_t want = std::clamp<size_t>(left / 2, std::min<size_t>(2048, left), size_t(1) << 17);
    size_t total = 0;
    auto count_keys = [&] {  // the lanes' key histogram (hist) and entry count (total)
      hist.assign(BucketQueue::kBuckets, 0);
      total = 0;
      for (const Lane& lane : lanes_) lane.queue.AddCounts(hist), total += lane.queue.size();
    };
    count_keys();
    if (total == 0) break;  // every region is done
    // The key below which about `collapses` collapses wait, by the histogram.
    auto threshold = [&](size_t collapses) {
      const size_t need = std::min(total, std::max<size_t>(1, size_t(double(collapses) / per_entry)));
      size_t acc = 0, bucket = 0;
      while (bucket < hist.size() && (acc += hist[bucket]) < need) ++bucket;
      return std::pair{BucketQueue::BucketTop(std::min(bucket, hist.size() - 1)), need};
    };
    const auto [tau, need] = threshold(want);
    // Each lane at most its share of what is left to the phase's end: a lane whose region is
    // cheap would otherwise run on to the threshold, far past the end, as fresh keys (lower
    // bounds, near zero where attributes dominate the cost) keep coming in under it, and take
    // dear collapses while cheap ones wait on the cuts.
    const size_t budget = std::max<size_t>(1, (left + nl - 1) / nl);
    // Where the last target may lie inside the chunk, the lanes first go to lower thresholds
    // aimed at it, and stop there once it is reached: nothing after the last target is needed,
    // and a chunk can run 128 k collapses past it and step them all back (a target of 99.9%).
    // Exact: a lane stopped at a threshold has only larger keys left, so the logs so far, merged,
    // are the start of the whole chunk's merged order, and the same cuts are found in them.
    const size_t last = targets_[order_.back()];
    auto stopped_now = [&] {  // a lane hit the error bound: the chunk's end is known too
      return std::any_of(lanes_.begin(), lanes_.end(), [](const Lane& lane) { return lane.HitErrorBound(); });
    };
    bool started = false;
    for (int step = 0; step < 4; ++step) {
      const size_t to_last = (alive_now() - last + 1) / 2;  // collapses
      if (to_last >= want) break;
      const float tau_last = threshold(to_last).first;
      if (!(tau_last < tau)) break;
      RunChunk(tau_last, budget, started);
      started = true;
      if (alive_now() <= last || stopped_now()) break;
      count_keys();
      if (total == 0) break;
    }
    if (!started || (alive_now() > last && !stopped_now())) RunChunk(tau, budget, started);

    // Nothing to look for when the chunk ends above the next target without hitting the error
    // bound (and no record wants the merged order).
    size_t chunk_collapses = 0;
    for (const Lane& lane : lanes_) chunk_collapses += lane.done.size();
    const bool any_stop = stopped_now();
    std::vector<Cut> cuts;
    std::vector<Merged> merged;
    if (opt_.record || any_stop || alive_now() <= targets_[order_[next_]]) cuts = MergeChunk(&merged);
    // Step back to each cut in turn to emit what it reached, then on to the chunk's end (or stay
    // at a terminal cut: the last target, the error bound).
    for (Lane& lane : lanes_) lane.undoable = false;
    std::vector<size_t> at(nl);
    for (size_t l = 0; l < nl; ++l) at[l] = lanes_[l].done.size();
    for (const Cut& cut : cuts) {
      MoveLanesTo(at, cut.at);
      sync();
      EmitReached(cut.stop);
      if (cut.stop) *stopped = true;
      terminal = cut.terminal;
      if (terminal) break;
    }
    if (!terminal) {
      std::vector<size_t> end(nl);
      for (size_t l = 0; l < nl; ++l) end[l] = lanes_[l].done.size();
      MoveLanesTo(at, end);
    }
    sync();
    if (opt_.record)
      for (const Merged& m : merged) Record(lanes_[m.lane].done[m.index], m.triangles);
    per_entry = std::clamp(double(chunk_collapses) / double(need), 0.01, 1.0);
    done = alive_tris_ <= phase_end;
  }
  for (Lane& lane : lanes_) {
    AddStats(lane.stats);
    clock_base_ = std::max(clock_base_, lane.clock + 1);  // the next loop's memos start after these
    lane.logging = false;
    lane.pops = {}, lane.done = {}, lane.undo = {}, lane.corners = {};
  }
  *ended = terminal || done;
  ++stats_.partitioned_phases;
  // What the next loop starts from: the queues (live entries), and the cuts.
  carried_.clear();
  if (!terminal) {
    for (Lane& lane : lanes_) {
      std::vector<HeapEntry> all = lane.queue.TakeAll();
      for (const HeapEntry& x : all)
        if (Live(x)) carried_.push_back(x);
    }
    was_cut_.resize(region_.size());
    for (size_t v = 0; v < region_.size(); ++v) was_cut_[v] = region_[v] == kBorderRegion;
  }
  return Status();
}

void Simplifier::RunChunk(float tau, size_t budget, bool resume) {
  if (!resume)
    for (Lane& lane : lanes_) {
      lane.pops.clear(), lane.done.clear(), lane.undo.clear(), lane.corners.clear();
      lane.logging = lane.undoable = true;
    }
  ParallelForEach(lanes_.size(), opt_.threads, [&](size_t l) {
    Lane& lane = lanes_[l];
    if (lane.HitErrorBound()) return;
    while (!lane.queue.empty() && lane.queue.Top().cost <= tau && lane.done.size() < budget) {
      const HeapEntry top = lane.queue.Top();
      size_t removed = 0;  // at most 2: parts are removed only on the last queue (SeedParts)
      const Popped kind = Step(lane, &removed);
      lane.pops.push_back({top, kind, uint8_t(removed)});
      if (kind == Popped::kStop) break;
    }
  });
}

std::vector<Simplifier::Cut> Simplifier::MergeChunk(std::vector<Merged>* merged) {
  const size_t nl = lanes_.size();
  std::vector<Cut> cuts;
  std::vector<size_t> pi(nl, 0), ci(nl, 0);
  size_t count = alive_tris_, t = next_;
  for (;;) {
    size_t best = nl;
    for (size_t l = 0; l < nl; ++l)
      if (pi[l] < lanes_[l].pops.size() &&
          (best == nl || simplify_internal::Before(lanes_[l].pops[pi[l]].entry, lanes_[best].pops[pi[best]].entry)))
        best = l;
    if (best == nl) break;
    const Lane::Pop& ev = lanes_[best].pops[pi[best]++];
    if (ev.kind == Popped::kStop) {
      cuts.push_back({ci, true, true});
      break;
    }
    if (ev.kind != Popped::kCollapsed) continue;
    ++ci[best];
    count -= ev.removed;
    if (opt_.record) merged->push_back({uint32_t(best), uint32_t(ci[best] - 1), count});
    bool crossed = false;
    while (t < order_.size() && count <= targets_[order_[t]]) ++t, crossed = true;
    const bool end = t == order_.size();
    if (crossed) cuts.push_back({ci, end, false});
    if (end) break;
  }
  return cuts;
}

void Simplifier::MoveLanesTo(std::vector<size_t>& at, const std::vector<size_t>& to) {
  for (size_t l = 0; l < lanes_.size(); ++l) {
    Lane& lane = lanes_[l];
    for (; at[l] > to[l]; --at[l]) Undo(lane);
    for (; at[l] < to[l]; ++at[l]) {
      const Lane::Done& d = lane.done[at[l]];
      Apply(lane, d.u, d.v, d.c, d.e);
    }
  }
}

Status Simplifier::Run(const std::vector<size_t>& targets, std::vector<Lod>* out, SimplifyStats* stats) {
  RETURN_IF_ERROR(Build());
  // Targets served largest first; results returned in the caller's order.
  targets_ = targets;
  order_.resize(targets.size());
  for (size_t i = 0; i < order_.size(); ++i) order_[i] = i;
  std::stable_sort(order_.begin(), order_.end(), [&](size_t x, size_t y) { return targets[x] > targets[y]; });
  out_ = out;
  out->assign(targets.size(), Lod{});
  next_ = 0;
  EmitReached(false);
  if (stats) *stats = stats_;
  if (next_ == order_.size()) return Status();
  start_tris_ = alive_tris_;

  // Large meshes: partitioned phases while there are at least two slabs' worth of triangles.
  bool stopped = false;
  size_t phase = 0;
  const size_t per_slab = opt_.slab_triangles;
  const bool partitioned = per_slab > 0 && opt_.partition_triangles > 0 && alive_tris_ >= opt_.partition_triangles;
  while (partitioned && !stopped && next_ < order_.size() && alive_tris_ >= 2 * per_slab) {
    bool ended = false;
    RETURN_IF_ERROR(RunPartitioned(std::min<size_t>(kMaxSlabs, alive_tris_ / per_slab), phase++, &ended, &stopped));
    if (!ended) break;
  }

  // The rest in one lane over the whole mesh.
  if (!stopped && next_ < order_.size()) {
    if (phase > 0) CompactLists();
    std::vector<Lane> one(1);
    Lane& lane = one[0];
    lane.mark.assign(pos_.size(), 0);
    lane.logging = opt_.record != nullptr;
    StartLoop(one);
    if (phase > 0) Reseed(one, std::move(carried_), was_cut_);
    else Seed(one), plain_ = {};
    if (opt_.remove_parts) SeedParts(lane);
    size_t since_poll = 0;
    while (next_ < order_.size() && !lane.queue.empty()) {
      if (++since_poll >= 4096) {
        since_poll = 0;
        RETURN_IF_ERROR(Poll());
      }
      size_t removed = 0;
      const Popped kind = Step(lane, &removed);
      if (kind == Popped::kStop) break;
      if (kind != Popped::kCollapsed) continue;
      alive_tris_ -= removed;
      max_error_ = std::max(max_error_, lane.max_error);
      if (opt_.record) {
        Record(lane.done.back(), alive_tris_);
        lane.done.clear();
      }
      EmitReached(false);
    }
    AddStats(lane.stats);
  }
  EmitReached(true);
  if (opt_.progress) opt_.progress(1.0);
  if (stats) *stats = stats_;
  return Status();
}

Status Simplifier::Replay(const std::vector<CollapseRecord>& record, size_t collapses, Lod* out) {
  RETURN_IF_ERROR(Build());
  Lane lane;
  if (collapses > record.size()) return OutOfRange("replay: " + std::to_string(collapses) + " collapses asked, the record has " + std::to_string(record.size()));
  for (size_t k = 0; k < collapses; ++k) {
    const CollapseRecord& r = record[k];
    if (r.mode == 4) {
      FindParts();
      continue;
    }
    if (r.mode == 3) {
      if (r.u >= part_alive_.size() || !part_alive_[r.u])
        return InvalidArgument("replay: part removal " + std::to_string(k) + " does not match this input (another input or options?)");
      lane.removed += RemovePart(r.u);
      lane.max_error = std::max(lane.max_error, r.error);
      continue;
    }
    EdgeInfo e;
    if (r.u >= pos_.size() || r.v >= pos_.size() || !alive_[r.u] || !alive_[r.v] || !FindEdge(r.u, r.v, &e))
      return InvalidArgument("replay: collapse " + std::to_string(k) + " does not match this input (another input or options?)");
    Candidate c;
    c.mode = r.mode;
    c.error = r.error;
    c.p = {r.p[0], r.p[1], r.p[2]};
    Apply(lane, r.u, r.v, c, e);
  }
  alive_tris_ -= lane.removed;
  max_error_ = lane.max_error;
  Emit(alive_tris_, out);
  return Status();
}

}  // namespace

StatusOr<Lod> ReplayCollapses(const std::vector<Primitive>& input, const std::vector<CollapseRecord>& record, size_t collapses,
                              const SimplifyOptions& options) {
  Simplifier s(input, options);
  Lod lod;
  RETURN_IF_ERROR(s.Replay(record, collapses, &lod));
  return lod;
}

std::vector<size_t> TargetsFromRatios(size_t triangles, const std::vector<double>& ratios) {
  std::vector<size_t> out;
  for (double r : ratios) out.push_back(std::max<size_t>(1, size_t(std::llround(std::clamp(r, 0.0, 1.0) * double(triangles)))));
  return out;
}

StatusOr<std::vector<Lod>> Simplify(const std::vector<Primitive>& input, const std::vector<size_t>& targets,
                                    const SimplifyOptions& options, SimplifyStats* stats) {
  if (targets.empty()) return InvalidArgument("no simplification targets");
  Simplifier s(input, options);
  std::vector<Lod> out;
  RETURN_IF_ERROR(s.Run(targets, &out, stats));
  return out;
}

}  // namespace lodsmith
