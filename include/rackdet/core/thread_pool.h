// A fixed pool of worker threads, passed into the stages that split work (no global pool).
#pragma once

#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace rackdet {

/// Contract: ParallelFor(n, fn) calls fn(i) exactly once for each i in [0, n) and returns
/// when all calls have returned (the paper's sync point). Calls may run concurrently on
/// different threads in any order, so fn must write only to its own slot i; results then
/// never depend on the thread count. A pool of one thread runs everything on the caller's
/// thread. ParallelFor may be called from one thread at a time.
class ThreadPool {
 public:
  explicit ThreadPool(int num_threads);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int size() const { return num_threads_; }
  void ParallelFor(int n, const std::function<void(int)>& fn);

 private:
  void WorkerLoop();

  int num_threads_;
  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable work_cv_;
  std::condition_variable done_cv_;
  const std::function<void(int)>* job_ = nullptr;
  int job_size_ = 0;
  int next_index_ = 0;
  int pending_ = 0;
  std::size_t generation_ = 0;
  bool stop_ = false;
};

}  // namespace rackdet
