#include "rackdet/core/thread_pool.h"

#include <stdexcept>

namespace rackdet {

ThreadPool::ThreadPool(int num_threads) : num_threads_(num_threads) {
  if (num_threads < 1) throw std::invalid_argument("ThreadPool needs at least one thread");
  // The caller's thread takes part in every ParallelFor, so n threads need n - 1 workers.
  for (int i = 1; i < num_threads; ++i) workers_.emplace_back([this] { WorkerLoop(); });
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  work_cv_.notify_all();
  for (auto& t : workers_) t.join();
}

void ThreadPool::ParallelFor(int n, const std::function<void(int)>& fn) {
  if (n <= 0) return;
  if (workers_.empty()) {
    for (int i = 0; i < n; ++i) fn(i);
    return;
  }
  std::unique_lock<std::mutex> lock(mutex_);
  job_ = &fn;
  job_size_ = n;
  next_index_ = 0;
  pending_ = n;
  ++generation_;
  work_cv_.notify_all();
  // The caller works too, then waits for the stragglers (the sync point).
  while (next_index_ < job_size_) {
    const int i = next_index_++;
    lock.unlock();
    fn(i);
    lock.lock();
    --pending_;
  }
  done_cv_.wait(lock, [this] { return pending_ == 0; });
  job_ = nullptr;
}

void ThreadPool::WorkerLoop() {
  std::size_t seen_generation = 0;
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    work_cv_.wait(lock, [&] {
      return stop_ || (job_ != nullptr && generation_ != seen_generation && next_index_ < job_size_);
    });
    if (stop_) return;
    seen_generation = generation_;
    while (job_ != nullptr && next_index_ < job_size_) {
      const int i = next_index_++;
      const auto* job = job_;
      lock.unlock();
      (*job)(i);
      lock.lock();
      if (--pending_ == 0) done_cv_.notify_all();
    }
  }
}

}  // namespace rackdet
