// The allocation budget the Draco decode runs under: what it charges, when it refuses, and that it
// touches nothing outside its scope and thread.
#include "io/alloc_budget.h"

#include <gtest/gtest.h>

#include <memory>
#include <new>
#include <thread>
#include <vector>

namespace lodsmith {
namespace {

TEST(AllocationBudget, ChargesWhatItsThreadAllocates) {
  AllocationBudget budget(1 << 20);
  std::vector<char> v(100000);
  EXPECT_GE(budget.charged(), 100000u);
  EXPECT_LT(budget.charged(), 200000u);
  EXPECT_FALSE(budget.exceeded());
  // Frees give nothing back: the budget bounds the work done, not only what is held.
  const size_t before = budget.charged();
  v = std::vector<char>();
  std::vector<char> w(100000);
  EXPECT_GE(budget.charged(), before + 100000u);
}

TEST(AllocationBudget, RefusesPastTheCeilingAndSaysSo) {
  AllocationBudget budget(1 << 20);
  EXPECT_THROW(std::vector<char>(2 << 20), std::bad_alloc);
  EXPECT_TRUE(budget.exceeded());
  // The refused allocation was not charged; smaller ones still fit.
  EXPECT_LT(budget.charged(), 1u << 20);
  std::vector<char> small(1000);
  EXPECT_EQ(small.size(), 1000u);
  // The nothrow and array forms are charged too.
  EXPECT_EQ(new (std::nothrow) char[2 << 20], nullptr);
  EXPECT_THROW(std::make_unique<char[]>(2 << 20), std::bad_alloc);
}

TEST(AllocationBudget, OpensAndClosesWithItsScope) {
  {
    AllocationBudget budget(64 << 10);
    EXPECT_THROW(std::vector<char>(128 << 10), std::bad_alloc);
  }
  std::vector<char> after(4 << 20);  // no budget open: unlimited again
  EXPECT_EQ(after.size(), 4u << 20);
}

TEST(AllocationBudget, NestedBudgetsAreAllCharged) {
  AllocationBudget outer(1 << 20);
  {
    AllocationBudget inner(8 << 20);  // a larger inner budget does not lift the outer ceiling
    EXPECT_THROW(std::vector<char>(2 << 20), std::bad_alloc);
    EXPECT_TRUE(outer.exceeded());
    EXPECT_FALSE(inner.exceeded());
    std::vector<char> v(100000);
    EXPECT_GE(inner.charged(), 100000u);
  }
  EXPECT_GE(outer.charged(), 100000u);
}

TEST(AllocationBudget, OtherThreadsAreNotCharged) {
  AllocationBudget budget(64 << 10);  // takes the thread's own few-byte state, not its work
  size_t size = 0;
  std::thread t([&] { size = std::vector<char>(4 << 20).size(); });
  t.join();
  EXPECT_EQ(size, 4u << 20);
  EXPECT_FALSE(budget.exceeded());
}

}  // namespace
}  // namespace lodsmith
