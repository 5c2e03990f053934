// The allocation budget the Draco decode runs under: what it charges, when it refuses, and that it
// touches nothing outside its scope and thread.
#include "io/alloc_budget.h"

#include <gtest/gtest.h>

#include <new>
#include <thread>
#include <vector>

namespace lodsmith {
namespace {

// Explicit calls of the global allocation functions: unlike new-expressions and std::allocator
// (which the compiler may elide when the memory is unused), these always reach operator new.
void AllocateAndFree(size_t bytes) { ::operator delete(::operator new(bytes)); }
void AllocateArrayAndFree(size_t bytes) { ::operator delete[](::operator new[](bytes)); }

TEST(AllocationBudget, ChargesWhatItsThreadAllocates) {
  AllocationBudget budget(1 << 20);
  AllocateAndFree(100000);
  EXPECT_EQ(budget.charged(), 100000u);
  EXPECT_FALSE(budget.exceeded());
  // Frees give nothing back: the budget bounds the work done, not only what is held.
  AllocateArrayAndFree(100000);
  EXPECT_EQ(budget.charged(), 200000u);
}

TEST(AllocationBudget, RefusesPastTheCeilingAndSaysSo) {
  AllocationBudget budget(1 << 20);
  EXPECT_THROW(AllocateAndFree(2 << 20), std::bad_alloc);
  EXPECT_TRUE(budget.exceeded());
  // The refused allocation was not charged; smaller ones still fit.
  EXPECT_LT(budget.charged(), 1u << 20);
  std::vector<char> small(1000);
  EXPECT_EQ(small.size(), 1000u);
  // The array and nothrow forms are charged too.
  EXPECT_THROW(AllocateArrayAndFree(2 << 20), std::bad_alloc);
  EXPECT_EQ(::operator new(2 << 20, std::nothrow), nullptr);
  EXPECT_EQ(::operator new[](2 << 20, std::nothrow), nullptr);
}

TEST(AllocationBudget, OpensAndClosesWithItsScope) {
  {
    AllocationBudget budget(64 << 10);
    EXPECT_THROW(AllocateAndFree(128 << 10), std::bad_alloc);
  }
  std::vector<char> after(4 << 20);  // no budget open: unlimited again
  EXPECT_EQ(after.size(), 4u << 20);
}

TEST(AllocationBudget, NestedBudgetsAreAllCharged) {
  AllocationBudget outer(1 << 20);
  {
    AllocationBudget inner(8 << 20);  // a larger inner budget does not lift the outer ceiling
    EXPECT_THROW(AllocateAndFree(2 << 20), std::bad_alloc);
    EXPECT_TRUE(outer.exceeded());
    EXPECT_FALSE(inner.exceeded());
    AllocateAndFree(100000);
    EXPECT_EQ(inner.charged(), 100000u);
  }
  EXPECT_EQ(outer.charged(), 100000u);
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
