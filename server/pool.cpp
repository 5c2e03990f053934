#include "server/pool.h"

namespace lodsmith::server {

WorkerPool::WorkerPool(unsigned threads, size_t capacity) : capacity_(capacity) {
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  for (unsigned i = 0; i < threads; ++i) threads_.emplace_back([this] { Loop(); });
}

WorkerPool::~WorkerPool() { Stop(); }

bool WorkerPool::Reserve(size_t n, bool force) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!force && reserved_ + n > capacity_) return false;
  reserved_ += n;
  return true;
}

void WorkerPool::Release(size_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  reserved_ -= std::min(n, reserved_);
}

void WorkerPool::Post(std::function<void()> task) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stop_) return;
    queue_.push_back(std::move(task));
  }
  cv_.notify_one();
}

void WorkerPool::Stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
    queue_.clear();
  }
  cv_.notify_all();
  for (std::thread& t : threads_)
    if (t.joinable()) t.join();
}

size_t WorkerPool::queued() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return queue_.size();
}
size_t WorkerPool::running() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return running_;
}
size_t WorkerPool::reserved() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return reserved_;
}

void WorkerPool::Loop() {
  for (;;) {
    std::function<void()> task;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [&] { return stop_ || !queue_.empty(); });
      if (stop_) return;
      task = std::move(queue_.front());
      queue_.pop_front();
      ++running_;
    }
    task();
    std::lock_guard<std::mutex> lock(mutex_);
    --running_;
  }
}

}  // namespace lodsmith::server
