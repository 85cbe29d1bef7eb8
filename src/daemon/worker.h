// The detection worker: one thread that runs the processor on the newest scan and hands the
// result back to the loop through an eventfd. The loop never waits for it.
//
// Contract: Submit/CancelPending/SetProcessor/TakeResults/idle are called from the loop's
// thread; Process()/ProcessInto() run on the worker's thread only, one scan at a time. At most one
// scan waits: a newer one replaces it (the newest scan wins) and the caller counts the drop.
#pragma once

#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/detector.h"
#include "rackdet/track/tracker.h"

namespace rackdet::daemon {

struct ScanJob;
struct ScanDone;

/// What the daemon runs on each scan: the real Detector behind an adapter (with the Tracker
/// when [tracking] is enabled), or a fake in tests.
class ScanProcessor {
 public:
  virtual ~ScanProcessor() = default;
  /// Called on the worker thread only, one scan at a time.
  virtual DetectionResult Process(const Scan& scan, const SearchHint& hint) = 0;
  /// The same into *result, a result of an earlier scan whose buffers may be reused (what
  /// the worker calls). By default Process above, assigned.
  virtual void ProcessInto(const Scan& scan, const SearchHint& hint, DetectionResult* result) {
    *result = Process(scan, hint);
  }
  /// The rack types it detects (the hello's "racks").
  virtual std::vector<std::string> rack_names() const = 0;
  /// It runs a tracker: ProcessJob then takes the jobs' odometry and target, and the worker
  /// gives it the scans without a valid beam too (the tracks coast through them).
  virtual bool tracking() const { return false; }
  /// What the worker calls for a job, on its thread, in scan order. By default ProcessInto
  /// on the job's scan and hint. A tracking processor hands the job's odometry (in order) and
  /// a changed target to its tracker, then tracks the scan: done->result gets the detections
  /// of the tracker's searches, done->tracks and done->tracker_stats the rest.
  virtual void ProcessJob(const ScanJob& job, ScanDone* done);
};

struct ScanJob {
  std::uint64_t seq = 0;
  Scan scan;
  SearchHint hint;
  double received = 0.0;  ///< [s] CLOCK_MONOTONIC when the loop got the scan
  /// No beam of the scan is valid: the result is empty without running the processor, so
  /// that nothing is ever detected in a scan that has no measurement.
  bool no_valid_beam = false;
  /// The odometry received since the previous job was handed over, in the order received
  /// (tracking only). A job that replaces a waiting one takes that one's samples first, so
  /// that the tracker sees every sample once, in order, whichever scans are dropped.
  std::vector<OdomSample> odometry;
  /// +1 at each change of the target: a tracking processor applies `hint` to its tracker
  /// when this differs from the last it applied (before the scan).
  std::uint64_t target_generation = 0;
};

struct ScanDone {
  std::uint64_t seq = 0;
  double stamp = 0.0;
  double received = 0.0;       ///< [s] CLOCK_MONOTONIC
  double processing_ms = 0.0;  ///< [ms] wall time of Process()
  DetectionResult result;
  std::string error;           ///< set if Process() threw (a bug): the loop logs it
  bool tracking = false;       ///< the processor tracks: `tracks` is this scan's
  std::vector<Track> tracks;   ///< the tracker's tracks after this scan
  TrackerStats tracker_stats;  ///< the tracker's counters after this scan
  std::uint64_t processor_epoch = 0;  ///< the processor that ran it (+1 per SetProcessor)
};

class DetectionWorker {
 public:
  explicit DetectionWorker(std::shared_ptr<ScanProcessor> processor);
  ~DetectionWorker();
  DetectionWorker(const DetectionWorker&) = delete;
  DetectionWorker& operator=(const DetectionWorker&) = delete;

  /// Readable when results are ready (EFD_NONBLOCK).
  int event_fd() const { return event_fd_; }
  /// Hands a scan over. True if it replaced a waiting scan, which is dropped.
  bool Submit(ScanJob job);
  /// Drops the waiting scan, if any (never the one in hand). True if there was one.
  bool CancelPending();
  /// The waiting scan, if any, is processed with `hint` (of `target_generation`) instead of
  /// the one it came with.
  void SetPendingHint(const SearchHint& hint, std::uint64_t target_generation);
  /// A scan is waiting: the next Submit would replace it.
  bool has_pending() const;
  /// The processor for the next scans; the scan in hand finishes with the old one. The
  /// odometry not yet handed to the old processor is dropped: a new tracker starts afresh.
  void SetProcessor(std::shared_ptr<ScanProcessor> processor);
  /// The processor's epoch: +1 per SetProcessor (ScanDone::processor_epoch).
  std::uint64_t processor_epoch() const;
  /// Finished scans in order; resets the eventfd.
  std::vector<ScanDone> TakeResults();
  /// The same into *done (cleared first; its capacity kept).
  void TakeResults(std::vector<ScanDone>* done);
  /// Finished scans the loop has published, handed back (*done is left empty): the worker
  /// reuses their buffers for later scans, so a scan allocates nothing in the worker once
  /// they have grown.
  void Recycle(std::vector<ScanDone>* done);
  /// A finished or replaced scan's job into *job (its scan's and odometry's buffers, the
  /// odometry cleared), if there is one; else *job is left as it is. The loop fills it for
  /// the next Submit, so that handing a scan over allocates nothing once they have grown.
  void TakeSpareJob(ScanJob* job);
  /// No scan waiting, none in hand, no result untaken.
  bool idle() const;
  /// A scan is in hand (being processed).
  bool busy() const;

 private:
  static constexpr std::size_t kMaxSpareJobs = 2;  // one in hand, one waiting
  void Run();
  /// Keeps a job's buffers for TakeSpareJob (at most kMaxSpareJobs). Under mutex_.
  void KeepSpare(ScanJob&& job);

  int event_fd_ = -1;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::shared_ptr<ScanProcessor> processor_;
  std::uint64_t processor_epoch_ = 0;
  std::optional<ScanJob> pending_;
  /// The odometry of a cancelled waiting job: the next job takes it first.
  std::vector<OdomSample> orphan_odometry_;
  bool in_hand_ = false;
  std::vector<ScanDone> done_;   // finished, in order
  std::vector<ScanDone> spare_;  // recycled, their buffers kept
  std::vector<ScanJob> spare_jobs_;  // finished or replaced jobs, their buffers kept (<= 2)
  bool stop_ = false;
  std::thread thread_;  // last: started once everything above exists
};

/// CLOCK_MONOTONIC [s].
double MonotonicNow();

}  // namespace rackdet::daemon
