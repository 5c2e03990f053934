// ParallelFor: splits [0, count) into contiguous chunks run on up to `threads` std::threads
// (0 = hardware concurrency). Chunk boundaries depend only on count and the thread count, and
// callers write disjoint outputs, so results never depend on scheduling. GatherInOrder collects
// variable-sized per-item outputs the same way, in item order; ParallelForEach hands out few
// items of uneven cost one at a time. An exception thrown in any chunk
// (say std::bad_alloc under a memory limit) reaches the caller after every chunk has finished,
// the lowest chunk's first; a thread that cannot be started runs its chunk on the caller's.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <system_error>
#include <thread>
#include <vector>

namespace lodsmith {

inline unsigned ResolveThreads(unsigned threads) {
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  return threads;
}

// fn(begin, end, chunk_index) for each chunk; blocks until all are done.
template <typename Fn>
void ParallelFor(size_t count, unsigned threads, Fn&& fn) {
  threads = unsigned(std::min<size_t>(ResolveThreads(threads), std::max<size_t>(count, 1)));
  if (threads <= 1 || count < 2) {
    fn(size_t(0), count, 0u);
    return;
  }
  std::vector<std::exception_ptr> errors(threads);
  auto guarded = [&fn, &errors](size_t b, size_t e, unsigned t) {
    try {
      fn(b, e, t);
    } catch (...) {
      errors[t] = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  const size_t step = (count + threads - 1) / threads;
  for (unsigned t = 1; t < threads; ++t) {
    const size_t b = std::min(count, t * step), e = std::min(count, b + step);
    try {
      pool.emplace_back([&guarded, b, e, t] { guarded(b, e, t); });
    } catch (const std::system_error&) {
      guarded(b, e, t);  // no thread to be had: this chunk on the caller's
    }
  }
  guarded(size_t(0), std::min(count, step), 0u);
  for (auto& th : pool) th.join();
  for (const std::exception_ptr& error : errors)
    if (error) std::rethrow_exception(error);
}

// fn(i) for i in [0, count) on up to `threads` threads, each taking the next item no thread has
// taken yet (for a few items of uneven cost; fn writes disjoint outputs).
template <typename Fn>
void ParallelForEach(size_t count, unsigned threads, Fn fn) {
  threads = unsigned(std::min<size_t>(ResolveThreads(threads), std::max<size_t>(count, 1)));
  std::atomic<size_t> next{0};
  ParallelFor(threads, threads, [&](size_t, size_t, unsigned) {
    for (size_t i; (i = next.fetch_add(1)) < count;) fn(i);
  });
}

// fn(i, out) for i in [0, count) on up to `threads` threads; the outputs concatenated in i order
// (the same on any thread count).
template <typename T, typename Fn>
std::vector<T> GatherInOrder(size_t count, unsigned threads, Fn fn) {
  std::vector<std::vector<T>> parts(ResolveThreads(threads));
  ParallelFor(count, threads, [&](size_t b, size_t e, unsigned chunk) {
    for (size_t i = b; i < e; ++i) fn(i, parts[chunk]);
  });
  size_t total = 0;
  for (const auto& part : parts) total += part.size();
  std::vector<T> out;
  out.reserve(total);
  for (const auto& part : parts) out.insert(out.end(), part.begin(), part.end());
  return out;
}

}  // namespace lodsmith
