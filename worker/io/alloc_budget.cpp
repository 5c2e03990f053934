#include "io/alloc_budget.h"

#include <cstdlib>
#include <new>

namespace lodsmith {
namespace {

// Constant-initialized, so reading it needs no TLS constructor (operator new runs before main
// and on threads being set up).
constinit thread_local AllocationBudget* t_budget = nullptr;

}  // namespace

AllocationBudget::AllocationBudget(size_t bytes) : limit_(bytes), left_(bytes), outer_(t_budget) { t_budget = this; }

AllocationBudget::~AllocationBudget() { t_budget = outer_; }

bool AllocationBudget::Charge(size_t bytes) noexcept {
  for (AllocationBudget* b = t_budget; b; b = b->outer_)
    if (bytes > b->left_) {
      b->exceeded_ = true;
      return false;
    }
  for (AllocationBudget* b = t_budget; b; b = b->outer_) b->left_ -= bytes;
  return true;
}

}  // namespace lodsmith

namespace {

void* Allocate(std::size_t n) {
  if (!lodsmith::AllocationBudget::Charge(n)) throw std::bad_alloc();
  for (;;) {
    if (void* p = std::malloc(n ? n : 1)) return p;
    std::new_handler handler = std::get_new_handler();
    if (!handler) throw std::bad_alloc();
    handler();
  }
}

void* AllocateNoThrow(std::size_t n) noexcept {
  try {
    return Allocate(n);
  } catch (...) {
    return nullptr;
  }
}

}  // namespace

void* operator new(std::size_t n) { return Allocate(n); }
void* operator new[](std::size_t n) { return Allocate(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return AllocateNoThrow(n); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return AllocateNoThrow(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
