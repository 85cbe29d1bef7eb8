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
  r->candidate_caps = r->rois_left_out = 0;
  r->raster_ms = r->match_ms = r->merge_ms = r->cascade_ms = r->icp_ms = 0;
}

/// *before's samples, then *after's, into *after; *before is left empty.
void PrependOdometry(std::vector<OdomSample>* before, std::vector<OdomSample>* after) {
  if (before->empty()) return;
  before->insert(before->end(), after->begin(), after->end());
  after->swap(*before);
  before->clear();
}

}  // namespace

void ScanProcessor::ProcessJob(const ScanJob& job, ScanDone* done) {
  ProcessInto(job.scan, job.hint, &done->result);
}

double MonotonicNow() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

DetectionWorker::DetectionWorker(std::shared_ptr<ScanProcessor> processor) : processor_(std::move(processor)) {
  event_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (event_fd_ < 0) throw std::runtime_error(std::string("eventfd: ") + std::strerror(errno));
  spare_jobs_.reserve(kMaxSpareJobs);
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
    PrependOdometry(replaced ? &pending_->odometry : &orphan_odometry_, &job.odometry);
    if (replaced) KeepSpare(std::move(*pending_));
    pending_ = std::move(job);
  }
  cv_.notify_one();
  return replaced;
}

void DetectionWorker::KeepSpare(ScanJob&& job) {
  if (spare_jobs_.size() >= kMaxSpareJobs) return;
  job.odometry.clear();
  spare_jobs_.push_back(std::move(job));
}

void DetectionWorker::TakeSpareJob(ScanJob* job) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (spare_jobs_.empty()) return;
  *job = std::move(spare_jobs_.back());
  spare_jobs_.pop_back();
}

bool DetectionWorker::CancelPending() {
  std::lock_guard<std::mutex> lock(mutex_);
  const bool had = pending_.has_value();
  if (had) {
    PrependOdometry(&orphan_odometry_, &pending_->odometry);
    orphan_odometry_.swap(pending_->odometry);
    KeepSpare(std::move(*pending_));
  }
  pending_.reset();
  return had;
}

void DetectionWorker::SetPendingHint(const SearchHint& hint, std::uint64_t target_generation) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (pending_) {
    pending_->hint = hint;
    pending_->target_generation = target_generation;
  }
}

bool DetectionWorker::has_pending() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return pending_.has_value();
}

void DetectionWorker::SetProcessor(std::shared_ptr<ScanProcessor> processor) {
  std::lock_guard<std::mutex> lock(mutex_);
  processor_ = std::move(processor);
  ++processor_epoch_;
  orphan_odometry_.clear();
  if (pending_) pending_->odometry.clear();
}

std::uint64_t DetectionWorker::processor_epoch() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return processor_epoch_;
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
    std::uint64_t epoch = 0;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [this] { return stop_ || pending_.has_value(); });
      if (stop_) return;
      job = std::move(*pending_);
      pending_.reset();
      in_hand_ = true;
      processor = processor_;
      epoch = processor_epoch_;
      if (!spare_.empty()) {  // a published result: its buffers are reused
        done = std::move(spare_.back());
        spare_.pop_back();
      }
    }
    done.error.clear();
    done.seq = job.seq;
    done.stamp = job.scan.stamp;
    done.received = job.received;
    done.processor_epoch = epoch;
    done.tracking = processor->tracking();
    done.tracks.clear();
    const double t0 = MonotonicNow();
    try {
      // A tracker sees every scan, so that its tracks coast through the empty ones; the
      // detections of a scan without a valid beam are empty whatever runs.
      if (!job.no_valid_beam || done.tracking) processor->ProcessJob(job, &done);
      if (job.no_valid_beam) ClearResult(&done.result);
    } catch (const std::exception& e) {
      done.error = e.what();  // reported by the loop; the daemon keeps running
      done.tracks.clear();
    }
    done.processing_ms = (MonotonicNow() - t0) * 1e3;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      done_.push_back(std::move(done));
      KeepSpare(std::move(job));
      in_hand_ = false;
    }
    const std::uint64_t one = 1;
    while (::write(event_fd_, &one, sizeof one) < 0 && errno == EINTR) {
    }
  }
}

}  // namespace rackdet::daemon
