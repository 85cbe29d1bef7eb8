#include "daemon/detector_processor.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <optional>

#include "daemon/startup_check.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/detect/detector.h"
#include "rackdet/formats/detector_io.h"
#include "rackdet/track/tracker.h"

namespace rackdet::daemon {

namespace {

/// The Detector with the pool it runs on, and the Tracker when tracking is enabled.
/// Process() and ProcessJob() are called by the worker thread only, one scan at a time, so
/// the pool is used from one thread at a time as ThreadPool requires, and the tracker (not
/// thread-safe) sees the odometry, the targets and the scans in order.
class DetectorProcessor : public ScanProcessor {
 public:
  DetectorProcessor(std::unique_ptr<Detector> detector, int threads,
                    const TrackingSection& tracking, const Pose2& T_base_sensor)
      : detector_(std::move(detector)), pool_(threads) {
    if (tracking.enabled) {
      tracker_ = std::make_unique<Tracker>(*detector_, tracking.config, T_base_sensor);
    }
  }

  DetectionResult Process(const Scan& scan, const SearchHint& hint) override {
    return detector_->Detect(scan, pool_, hint);
  }
  void ProcessInto(const Scan& scan, const SearchHint& hint, DetectionResult* result) override {
    detector_->Detect(scan, pool_, hint, result);
  }
  std::vector<std::string> rack_names() const override { return detector_->rack_names(); }
  bool tracking() const override { return tracker_ != nullptr; }

  void ProcessJob(const ScanJob& job, ScanDone* done) override {
    if (!tracker_) {
      ScanProcessor::ProcessJob(job, done);
      return;
    }
    // Odometry first: the tracker interpolates it to the scan's stamp. What it ignores it
    // counts (the loop's OdometryGate has told the client already).
    for (const OdomSample& odom : job.odometry) tracker_->AddOdometry(odom);
    if (!applied_target_ || *applied_target_ != job.target_generation) {
      applied_target_ = job.target_generation;
      // A cleared target ends the docking: the tracks go and, with auto_start, start again
      // from the full detector's detections.
      if (job.hint.rack.empty() && !job.hint.T_sensor_rack)
        tracker_->Reset();
      else
        tracker_->SetTarget(job.hint);
    }
    tracker_->Process(job.scan, pool_, &done->result);
    done->tracks = tracker_->tracks();
    done->tracker_stats = tracker_->stats();
  }

 private:
  std::unique_ptr<Detector> detector_;
  ThreadPool pool_;
  std::unique_ptr<Tracker> tracker_;             ///< after detector_, which it borrows
  std::optional<std::uint64_t> applied_target_;  ///< ScanJob::target_generation applied
};

/// The models directory exists and holds the rack types asked for; the reasons name the key
/// (ConfigValueError), so that start-up points at the value in the file.
void CheckModels(const DetectorSection& d) {
  struct stat st {};
  if (::stat(d.models_dir.c_str(), &st) != 0) {
    throw ConfigValueError("detector.models_dir",
                           "'" + d.models_dir + "': " + std::strerror(errno));
  }
  if (!S_ISDIR(st.st_mode)) {
    throw ConfigValueError("detector.models_dir", "'" + d.models_dir + "' is not a directory");
  }
  const std::vector<std::string> available = AvailableRacks(d.models_dir);
  if (available.empty()) {
    throw ConfigValueError(
        "detector.models_dir",
        "'" + d.models_dir + "' holds no rack type (each needs <rack>.rack, .cascade and .refs)");
  }
  for (std::size_t i = 0; i < d.racks.size(); ++i) {
    if (std::find(available.begin(), available.end(), d.racks[i]) != available.end()) continue;
    std::string known;
    for (const auto& r : available) known += (known.empty() ? "" : ", ") + r;
    throw ConfigValueError(
        "detector.racks[" + std::to_string(i) + "]",
        "no rack type '" + d.racks[i] + "' in '" + d.models_dir + "' (it has " + known + ")");
  }
}

}  // namespace

std::unique_ptr<ScanProcessor> MakeDetectorProcessor(const DaemonConfig& config) {
  CheckModels(config.detector);
  // Every [detector] parameter, validated when the file was read. A model file that does
  // not load throws here, naming the file.
  auto detector =
      LoadDetector(config.detector.models_dir, config.detector.racks, config.detector.config);
  return std::make_unique<DetectorProcessor>(std::move(detector), config.detector.threads,
                                             config.tracking, config.mounting.T_base_sensor);
}

}  // namespace rackdet::daemon
