// The embedded worker pool: N threads taking tasks from one queue. The queue is bounded by
// admission: a job reserves its tasks' slots when it is submitted (Reserve fails at once when
// the queue is full, so the caller can answer RESOURCE_EXHAUSTED instead of hanging), and each
// task it posts uses one of them.
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace lodsmith::server {

class WorkerPool {
 public:
  WorkerPool(unsigned threads, size_t capacity);
  ~WorkerPool();

  // Reserves `n` task slots; false (nothing reserved) when that would exceed the capacity.
  // `force` reserves regardless (jobs requeued after a restart).
  bool Reserve(size_t n, bool force = false);
  void Release(size_t n);
  // Queues a task (FIFO). The caller accounts for its slot with Release after it ran.
  void Post(std::function<void()> task);

  // Stops the threads after their current task; queued tasks are dropped.
  void Stop();

  unsigned threads() const { return unsigned(threads_.size()); }
  size_t queued() const;
  size_t running() const;
  size_t reserved() const;
  size_t capacity() const { return capacity_; }

 private:
  void Loop();
  const size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> queue_;
  size_t reserved_ = 0, running_ = 0;
  bool stop_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace lodsmith::server
