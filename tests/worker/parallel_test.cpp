// ParallelFor / GatherInOrder: every item once, outputs in item order on any thread count, and
// an exception in a worker thread reaches the caller instead of terminating the process.
#include "core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <string>

namespace lodsmith {
namespace {

TEST(Parallel, EveryItemOnceInChunksOfTheThreadCount) {
  for (unsigned threads : {1u, 2u, 3u, 8u}) {
    std::vector<int> seen(1001, 0);
    std::atomic<unsigned> chunks{0};
    ParallelFor(seen.size(), threads, [&](size_t b, size_t e, unsigned) {
      ++chunks;
      for (size_t i = b; i < e; ++i) ++seen[i];
    });
    for (int s : seen) ASSERT_EQ(s, 1) << threads;
    EXPECT_EQ(chunks.load(), threads) << threads;
  }
}

TEST(Parallel, GatherInOrderIsTheSameOnAnyThreadCount) {
  auto gather = [](unsigned threads) {
    return GatherInOrder<size_t>(500, threads, [](size_t i, auto& out) {
      for (size_t k = 0; k < i % 4; ++k) out.push_back(i * 10 + k);
    });
  };
  const auto one = gather(1);
  EXPECT_EQ(one.size(), 125u * (0 + 1 + 2 + 3));
  for (unsigned threads : {2u, 3u, 7u}) EXPECT_EQ(gather(threads), one) << threads;
}

TEST(Parallel, ForEachRunsEveryItemOnce) {
  for (unsigned threads : {1u, 2u, 5u, 16u}) {
    std::vector<int> seen(9, 0);
    ParallelForEach(seen.size(), threads, [&](size_t i) { ++seen[i]; });
    for (int s : seen) ASSERT_EQ(s, 1) << threads;
  }
  ParallelForEach(0, 4, [](size_t) { FAIL() << "no items"; });
}

TEST(Parallel, AnExceptionInAWorkerThreadReachesTheCaller) {
  // Chunk 2 of 4 runs on a worker thread: without propagation this would terminate the process.
  try {
    ParallelFor(400, 4, [](size_t, size_t, unsigned chunk) {
      if (chunk == 2) throw std::runtime_error("chunk 2 failed");
    });
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), "chunk 2 failed");
  }
  // Several failing chunks: the lowest one's, after all have finished.
  std::atomic<int> finished{0};
  try {
    ParallelFor(400, 4, [&](size_t, size_t, unsigned chunk) {
      ++finished;
      if (chunk >= 1) throw std::runtime_error("chunk " + std::to_string(chunk));
    });
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), "chunk 1");
  }
  EXPECT_EQ(finished.load(), 4);
  EXPECT_THROW(GatherInOrder<int>(100, 3, [](size_t i, auto&) {
                 if (i == 99) throw std::bad_alloc();
               }),
               std::bad_alloc);
}

}  // namespace
}  // namespace lodsmith
