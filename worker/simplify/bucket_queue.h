// The simplifier's candidate queue: an exact min-queue of 16-byte entries keyed by a float cost
// (see BucketQueue). Internal to worker/simplify; a header of its own so it can be tested alone.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

namespace lodsmith::simplify_internal {

// Heap entries are 16 bytes and self-contained: the key, the pair (u < v) and the low 16 bits of
// the vertex versions it was keyed at, so a pop or a clean-up reads no side table (a version
// that wrapped around only lets a stale duplicate through, which is evaluated afresh like any
// other). Ties go to the lower pair (deterministic).
struct HeapEntry {
  float cost;
  uint32_t u, v;
  uint16_t ver_u, ver_v;
};
static_assert(sizeof(HeapEntry) == 16);

// 4-ary min-heap on (cost, u, v): a node's children share one cache line, half the depth of a
// binary heap (the heap was the simplifier's top cost).
inline bool Before(const HeapEntry& a, const HeapEntry& b) {
  if (a.cost != b.cost) return a.cost < b.cost;
  return a.u != b.u ? a.u < b.u : a.v < b.v;
}

inline void SiftUp(std::vector<HeapEntry>& h, size_t i) {
  const HeapEntry x = h[i];
  while (i > 0) {
    const size_t parent = (i - 1) / 4;
    if (!Before(x, h[parent])) break;
    h[i] = h[parent];
    i = parent;
  }
  h[i] = x;
}

inline void SiftDown(std::vector<HeapEntry>& h, size_t i) {
  const size_t n = h.size();
  const HeapEntry x = h[i];
  for (;;) {
    const size_t first = 4 * i + 1;
    if (first >= n) break;
    size_t best = first;
    const size_t last = std::min(first + 4, n);
    for (size_t c = first + 1; c < last; ++c)
      if (Before(h[c], h[best])) best = c;
    if (!Before(h[best], x)) break;
    h[i] = h[best];
    i = best;
  }
  h[i] = x;
}

inline void MakeHeap(std::vector<HeapEntry>& h) {
  if (h.size() < 2) return;
  for (size_t i = (h.size() - 2) / 4 + 1; i-- > 0;) SiftDown(h, i);
}

inline HeapEntry PopHeap(std::vector<HeapEntry>& h) {
  const HeapEntry top = h[0];
  h[0] = h.back();
  h.pop_back();
  if (!h.empty()) SiftDown(h, 0);
  return top;
}

// Exact min-queue on (cost, u, v) for non-negative costs. Entries are spread over buckets by the
// top 16 bits of their float cost (exponent and 7 mantissa bits: 128 buckets per octave; for
// non-negative floats the bits order like the values), and only the lowest non-empty bucket is
// kept as a 4-ary heap: pushes above it are appends, and pops sift inside a bucket that fits in
// cache, where one heap over millions of entries missed the cache at every level. Entries two or
// more octaves above the lowest bucket wait unsorted in one list per octave, spread into their
// buckets when the lowest bucket comes within an octave of them: most keys land far above the
// minimum (two thirds of the pushes on a remesh), and one list tail per octave stays in cache
// where a tail per bucket did not. Entries come out in the same order as from a single heap.
class BucketQueue {
 public:
  BucketQueue()
      : buckets_(kBuckets), heaped_(kBuckets, 0), nonempty_((kBuckets + 63) / 64, 0), pending_(kOctaves),
        waiting_((kOctaves + 63) / 64, 0) {}
  bool empty() const { return size_ == 0; }
  size_t size() const { return size_; }
  // The next entry Pop() returns (not empty).
  const HeapEntry& Top() const { return buckets_[cur_][0]; }

  // Key histogram for choosing thresholds: hist[b] += entries in bucket b (an octave's waiting
  // entries count at its first bucket); hist has kBuckets slots.
  void AddCounts(std::vector<size_t>& hist) const {
    hist.resize(kBuckets, 0);
    for (size_t b = FirstSet(nonempty_, 0, kBuckets); b < kBuckets; b = FirstSet(nonempty_, b + 1, kBuckets))
      hist[b] += buckets_[b].size();
    for (size_t o = FirstSet(waiting_, 0, kOctaves); o < kOctaves; o = FirstSet(waiting_, o + 1, kOctaves))
      hist[std::min(o * 128, kBuckets - 1)] += pending_[o].size();
  }
  static constexpr int kShift = 16;
  static constexpr size_t kBuckets = (0x7F800000u >> kShift) + 1;  // +inf is the last
  // The largest key of bucket b (every key in buckets <= b is <= it).
  static float BucketTop(size_t b) {
    if (b + 1 >= kBuckets) return std::numeric_limits<float>::infinity();
    const uint32_t bits = uint32_t((b + 1) << kShift) - 1;
    float f;
    std::memcpy(&f, &bits, 4);
    return f;
  }

  void Build(std::vector<HeapEntry>&& entries) {
    cur_ = kBuckets;
    for (const HeapEntry& e : entries) cur_ = std::min(cur_, BucketOf(e.cost));
    std::vector<uint32_t> count(kBuckets, 0), far(kOctaves, 0);
    for (const HeapEntry& e : entries) {
      const size_t b = BucketOf(e.cost);
      if (Far(b)) ++far[OctaveOf(b)];
      else ++count[b];
    }
    for (size_t b = 0; b < kBuckets; ++b) buckets_[b].reserve(count[b]);
    for (size_t o = 0; o < kOctaves; ++o) pending_[o].reserve(far[o]);
    for (const HeapEntry& e : entries) Place(e);
    size_ = entries.size();
    entries = {};
    Advance(0);
  }
  void Push(const HeapEntry& e) {
    ++size_;
    const size_t b = Place(e);
    if (b == kBuckets) return;  // waits in its octave's list
    if (b < cur_) {
      cur_ = b;  // was empty: one entry is a heap
      heaped_[b] = 1;
    }
  }
  HeapEntry Pop() {
    std::vector<HeapEntry>& h = buckets_[cur_];
    const HeapEntry top = PopHeap(h);
    --size_;
    if (h.empty()) {
      heaped_[cur_] = 0;
      ClearBit(nonempty_, cur_);
      Advance(cur_);
    }
    return top;
  }
  // Every entry, in no particular order; the queue is left empty.
  std::vector<HeapEntry> TakeAll() {
    std::vector<HeapEntry> all;
    all.reserve(size_);
    for (size_t b = FirstSet(nonempty_, 0, kBuckets); b < kBuckets; b = FirstSet(nonempty_, b + 1, kBuckets))
      all.insert(all.end(), buckets_[b].begin(), buckets_[b].end());
    for (size_t o = FirstSet(waiting_, 0, kOctaves); o < kOctaves; o = FirstSet(waiting_, o + 1, kOctaves))
      all.insert(all.end(), pending_[o].begin(), pending_[o].end());
    *this = BucketQueue();
    return all;
  }
  // Keeps the entries `keep` accepts (in place, in order).
  template <typename Keep>
  void Filter(Keep keep) {
    size_ = 0;
    auto filter = [&](std::vector<HeapEntry>& h) {
      size_t kept = 0;
      for (const HeapEntry& x : h)
        if (keep(x)) h[kept++] = x;
      h.resize(kept);
      size_ += kept;
      return kept;
    };
    for (size_t b = 0; b < kBuckets; ++b) {
      if (buckets_[b].empty()) continue;
      heaped_[b] = 0;
      if (filter(buckets_[b]) == 0) ClearBit(nonempty_, b);
    }
    for (size_t o = 0; o < kOctaves; ++o)
      if (!pending_[o].empty() && filter(pending_[o]) == 0) ClearBit(waiting_, o);
    Advance(0);
  }

 private:
  static constexpr size_t kOctaves = kBuckets / 128 + 1;
  static size_t BucketOf(float cost) {
    if (!(cost > 0)) return 0;  // 0, -0 (and NaN) first
    uint32_t u;
    std::memcpy(&u, &cost, 4);
    return std::min<size_t>(u >> kShift, kBuckets - 1);
  }
  static size_t OctaveOf(size_t bucket) { return bucket / 128; }
  // Whether bucket b is two or more octaves above the lowest bucket (never when empty).
  bool Far(size_t b) const { return cur_ < kBuckets && OctaveOf(b) >= OctaveOf(cur_) + 2; }
  // Into its bucket (returned) or, when far, its octave's list (returns kBuckets).
  size_t Place(const HeapEntry& e) {
    const size_t b = BucketOf(e.cost);
    if (Far(b)) {
      const size_t o = OctaveOf(b);
      pending_[o].push_back(e);
      SetBit(waiting_, o);
      return kBuckets;
    }
    buckets_[b].push_back(e);
    SetBit(nonempty_, b);
    if (heaped_[b]) SiftUp(buckets_[b], buckets_[b].size() - 1);
    return b;
  }
  static void SetBit(std::vector<uint64_t>& bits, size_t i) { bits[i / 64] |= uint64_t(1) << (i % 64); }
  static void ClearBit(std::vector<uint64_t>& bits, size_t i) { bits[i / 64] &= ~(uint64_t(1) << (i % 64)); }
  // The first set bit at or after `from`, or `none`.
  static size_t FirstSet(const std::vector<uint64_t>& bits, size_t from, size_t none) {
    for (size_t w = from / 64; w < bits.size(); ++w) {
      uint64_t word = bits[w];
      if (w == from / 64) word &= ~uint64_t(0) << (from % 64);
      if (word) return w * 64 + size_t(__builtin_ctzll(word));
    }
    return none;
  }
  // Makes cur_ the lowest non-empty bucket at or above `from`, first spreading every waiting
  // octave within one of it into its buckets.
  void Advance(size_t from) {
    for (;;) {
      const size_t b = FirstSet(nonempty_, from, kBuckets);
      const size_t o = FirstSet(waiting_, 0, kOctaves);
      if (o < kOctaves && (b == kBuckets || o <= OctaveOf(b) + 1)) {
        std::vector<HeapEntry> list;
        list.swap(pending_[o]);
        ClearBit(waiting_, o);
        cur_ = kBuckets;  // nothing is far while spreading
        for (const HeapEntry& e : list) Place(e);
        continue;
      }
      cur_ = b;
      if (cur_ < kBuckets && !heaped_[cur_]) {
        MakeHeap(buckets_[cur_]);
        heaped_[cur_] = 1;
      }
      return;
    }
  }

  std::vector<std::vector<HeapEntry>> buckets_;
  std::vector<uint8_t> heaped_;      // the bucket is a heap (pushes sift up)
  std::vector<uint64_t> nonempty_;   // one bit per bucket
  std::vector<std::vector<HeapEntry>> pending_;  // per octave: entries not yet in their bucket
  std::vector<uint64_t> waiting_;                // one bit per octave with pending entries
  size_t cur_ = kBuckets;            // the lowest non-empty bucket (always a heap)
  size_t size_ = 0;
};

}  // namespace lodsmith::simplify_internal
