#include "daemon/worker.h"

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <sys/eventfd.h>
#include <time.h>
#include <unistd.h>

namespace rackdet::daemon {

namespace {

// An empty result, as a default-constructed one, keeping the vectors' capacity.
void ClearResult(DetectionResult* r) {
  r->detections.clear();
  r->rois.clear();
  r->candidates = r->accepted = 0;
  r->raster_ms = r->match_ms = r->merge_ms = r->cascade_ms = r->icp_ms = 0;
}

}  // namespace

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
  std::vector<ScanDone> out;
  TakeResults(&out);
  return out;
}

void DetectionWorker::TakeResults(std::vector<ScanDone>* out) {
  out->clear();
  std::uint64_t counter = 0;
  // Reset before taking, so a result finished in between raises the eventfd again.
  while (::read(event_fd_, &counter, sizeof counter) < 0 && errno == EINTR) {
  }
  std::lock_guard<std::mutex> lock(mutex_);
  for (ScanDone& d : done_) out->push_back(std::move(d));
  done_.clear();
}

void DetectionWorker::Recycle(std::vector<ScanDone>* done) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (ScanDone& d : *done) spare_.push_back(std::move(d));
  }
  done->clear();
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
    ScanDone done;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [this] { return stop_ || pending_.has_value(); });
      if (stop_) return;
      job = std::move(*pending_);
      pending_.reset();
      in_hand_ = true;
      processor = processor_;
      if (!spare_.empty()) {  // a published result: its buffers are reused
        done = std::move(spare_.back());
        spare_.pop_back();
      }
    }
    done.error.clear();
    done.seq = job.seq;
    done.stamp = job.scan.stamp;
    done.received = job.received;
    const double t0 = MonotonicNow();
    try {
      if (job.no_valid_beam)
        ClearResult(&done.result);
      else
        processor->ProcessInto(job.scan, job.hint, &done.result);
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
