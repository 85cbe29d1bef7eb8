#include "daemon/worker.h"

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>

namespace rackdet::daemon {

double MonotonicNow() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

DetectionWorker::DetectionWorker(std::shared_ptr<ScanProcessor> processor) : processor_(std::move(processor)) {
  event_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (event_fd_ < 0) throw std::runtime_error(std::string("eventfd: ") + std::strerror(errno));
  thread_ = std::thread([this] { Run(); });
}

DetectionWorker::~DetectionWorker() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
    pending_.reset();
  }
  cv_.notify_all();
  thread_.join();
  ::close(event_fd_);
}

bool DetectionWorker::Submit(ScanJob job) {
  bool replaced = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    replaced = pending_.has_value();
    pending_ = std::move(job);
  }
  cv_.notify_one();
  return replaced;
}

bool DetectionWorker::CancelPending() {
  std::lock_guard<std::mutex> lock(mutex_);
  const bool had = pending_.has_value();
  pending_.reset();
  return had;
}

void DetectionWorker::SetPendingHint(const SearchHint& hint) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (pending_) pending_->hint = hint;
}

bool DetectionWorker::has_pending() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return pending_.has_value();
}

void DetectionWorker::SetProcessor(std::shared_ptr<ScanProcessor> processor) {
  std::lock_guard<std::mutex> lock(mutex_);
  processor_ = std::move(processor);
}

std::vector<ScanDone> DetectionWorker::TakeResults() {
  std::uint64_t counter = 0;
  // Reset before taking, so a result finished in between raises the eventfd again.
  while (::read(event_fd_, &counter, sizeof counter) < 0 && errno == EINTR) {
  }
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<ScanDone> out(std::make_move_iterator(done_.begin()), std::make_move_iterator(done_.end()));
  done_.clear();
  return out;
}

bool DetectionWorker::idle() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return !pending_ && !in_hand_ && done_.empty();
}

bool DetectionWorker::busy() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return in_hand_;
}

void DetectionWorker::Run() {
  for (;;) {
    ScanJob job;
    std::shared_ptr<ScanProcessor> processor;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [this] { return stop_ || pending_.has_value(); });
      if (stop_) return;
      job = std::move(*pending_);
      pending_.reset();
      in_hand_ = true;
      processor = processor_;
    }
    ScanDone done;
    done.seq = job.seq;
    done.stamp = job.scan.stamp;
    done.received = job.received;
    const double t0 = MonotonicNow();
    try {
      if (!job.no_valid_beam) done.result = processor->Process(job.scan, job.hint);
    } catch (const std::exception& e) {
      done.error = e.what();  // reported by the loop; the daemon keeps running
    }
    done.processing_ms = (MonotonicNow() - t0) * 1e3;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      done_.push_back(std::move(done));
      in_hand_ = false;
    }
    const std::uint64_t one = 1;
    while (::write(event_fd_, &one, sizeof one) < 0 && errno == EINTR) {
    }
  }
}

}  // namespace rackdet::daemon
