// A ceiling on what one thread may allocate while a scope is open, for a third-party decoder that
// sizes its buffers from counts in its input and has no limit of its own (Draco: a 323-byte
// stream can declare 2^31 texture-coordinate orientation flags and loop over them; CI's fuzzer
// saw one ask for 5.7 GB). While an AllocationBudget is open, every global operator new on its
// thread is charged against it; past the ceiling, operator new throws std::bad_alloc (the
// nothrow forms return null), which the decoder's caller turns into a status. Charges are
// cumulative (a free gives nothing back), so the budget bounds the decoder's work as well as its
// memory: its loops fill what it allocated.
//
// The .cpp replaces the global operator new/delete (the non-aligned forms, over malloc/free, with
// the standard new-handler loop) of every program it is linked into, which every program using a
// budget is; with no budget open they behave as the standard ones. Budgets nest: an allocation is
// charged to every budget open on its thread, and refused when any of them cannot take it. Other
// threads are not charged.
#pragma once

#include <cstddef>

namespace lodsmith {

class AllocationBudget {
 public:
  explicit AllocationBudget(size_t bytes);
  ~AllocationBudget();
  AllocationBudget(const AllocationBudget&) = delete;
  AllocationBudget& operator=(const AllocationBudget&) = delete;

  // True once an allocation was refused for this budget.
  bool exceeded() const { return exceeded_; }
  size_t charged() const { return limit_ - left_; }
  size_t limit() const { return limit_; }

  // Charges `bytes` to every budget open on this thread; false (nothing charged, the budget that
  // could not take it marked exceeded) when one cannot. True when none is open.
  static bool Charge(size_t bytes) noexcept;

 private:
  size_t limit_, left_;
  bool exceeded_ = false;
  AllocationBudget* outer_;
};

}  // namespace lodsmith
