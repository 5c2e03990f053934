// The simplifier's candidate queue against a plain ordered model: pops must come out in exactly
// (cost, u, v) order through builds, pushes below, at and far above the minimum, and clean-ups.
#include "simplify/bucket_queue.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <tuple>

namespace lodsmith::simplify_internal {
namespace {

using Key = std::tuple<float, uint32_t, uint32_t>;
Key KeyOf(const HeapEntry& e) { return {e.cost, e.u, e.v}; }

class Model {
 public:
  void Push(const HeapEntry& e) { set_.insert(KeyOf(e)); }
  Key Pop() {
    const Key k = *set_.begin();
    set_.erase(set_.begin());
    return k;
  }
  template <typename Keep>
  void Filter(Keep keep) {
    for (auto it = set_.begin(); it != set_.end();) it = keep(*it) ? std::next(it) : set_.erase(it);
  }
  size_t size() const { return set_.size(); }
  float Min() const { return std::get<0>(*set_.begin()); }

 private:
  std::multiset<Key> set_;
};

// Costs over many octaves, with exact zeros, ties and infinities.
float RandomCost(std::mt19937& rng, float around) {
  std::uniform_int_distribution<int> kind(0, 9);
  switch (kind(rng)) {
    case 0: return 0.f;
    case 1: return std::numeric_limits<float>::infinity();
    case 2: return around;  // ties with the minimum
    case 3: return around * std::uniform_real_distribution<float>(0.5f, 1.0f)(rng);  // below it
    default: return around * std::exp2(std::uniform_real_distribution<float>(-2.f, 40.f)(rng));  // far above
  }
}

TEST(BucketQueue, PopsInExactOrderThroughPushesAndCleanUps) {
  for (uint32_t seed : {1u, 2u, 3u}) {
    std::mt19937 rng(seed);
    uint32_t next_id = 0;
    auto entry = [&](float cost) { return HeapEntry{cost, next_id++, 7, 0, 0}; };
    BucketQueue q;
    Model m;
    std::vector<HeapEntry> initial;
    for (int i = 0; i < 20000; ++i) initial.push_back(entry(RandomCost(rng, 1e-6f)));
    initial.push_back(initial[5]);  // an exact duplicate
    for (const HeapEntry& e : initial) m.Push(e);
    q.Build(std::move(initial));
    ASSERT_EQ(q.size(), m.size());
    for (int step = 0; step < 60000 && m.size() > 0; ++step) {
      const int op = std::uniform_int_distribution<int>(0, 99)(rng);
      if (op < 45) {
        const HeapEntry e = entry(RandomCost(rng, std::max(m.Min(), 1e-20f)));
        q.Push(e);
        m.Push(e);
      } else if (op < 99) {
        ASSERT_FALSE(q.empty());
        const Key got = KeyOf(q.Pop()), want = m.Pop();
        ASSERT_EQ(got, want) << "seed " << seed << " step " << step;
      } else {
        auto keep = [](uint32_t u) { return u % 3 != 0; };
        q.Filter([&](const HeapEntry& e) { return keep(e.u); });
        m.Filter([&](const Key& k) { return keep(std::get<1>(k)); });
      }
      ASSERT_EQ(q.size(), m.size()) << "seed " << seed << " step " << step;
    }
    // What is left, taken out (as the simplifier carries queues from one phase to the next) and
    // built again, pops the same.
    std::vector<HeapEntry> all = q.TakeAll();
    EXPECT_TRUE(q.empty());
    ASSERT_EQ(all.size(), m.size());
    std::multiset<Key> taken;
    for (const HeapEntry& e : all) taken.insert(KeyOf(e));
    Model copy = m;
    for (const Key& k : taken) ASSERT_EQ(k, copy.Pop());
    q.Build(std::move(all));
    while (m.size() > 0) ASSERT_EQ(KeyOf(q.Pop()), m.Pop());
    EXPECT_TRUE(q.empty());
  }
}

TEST(BucketQueue, AnEmptiedQueueTakesAnyKeyAgain) {
  BucketQueue q;
  q.Build({});
  EXPECT_TRUE(q.empty());
  q.Push({1e30f, 1, 2, 0, 0});
  q.Push({1e-30f, 3, 4, 0, 0});
  q.Push({1.f, 5, 6, 0, 0});
  EXPECT_EQ(q.Pop().u, 3u);
  EXPECT_EQ(q.Pop().u, 5u);
  q.Push({0.f, 7, 8, 0, 0});  // below everything popped so far
  EXPECT_EQ(q.Pop().u, 7u);
  EXPECT_EQ(q.Pop().u, 1u);
  EXPECT_TRUE(q.empty());
}

}  // namespace
}  // namespace lodsmith::simplify_internal
