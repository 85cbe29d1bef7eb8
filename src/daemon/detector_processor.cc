#include "daemon/detector_processor.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "daemon/startup_check.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/detect/detector.h"
#include "rackdet/formats/detector_io.h"

namespace rackdet::daemon {

namespace {

/// The Detector with the pool it runs on. Process() is called by the worker thread only, so
/// the pool is used from one thread at a time as ThreadPool requires.
class DetectorProcessor : public ScanProcessor {
 public:
  DetectorProcessor(std::unique_ptr<Detector> detector, int threads)
      : detector_(std::move(detector)), pool_(threads) {}

  DetectionResult Process(const Scan& scan, const SearchHint& hint) override {
    return detector_->Detect(scan, pool_, hint);
  }
  void ProcessInto(const Scan& scan, const SearchHint& hint, DetectionResult* result) override {
    detector_->Detect(scan, pool_, hint, result);
  }
  std::vector<std::string> rack_names() const override { return detector_->rack_names(); }

 private:
  std::unique_ptr<Detector> detector_;
  ThreadPool pool_;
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
  return std::make_unique<DetectorProcessor>(std::move(detector), config.detector.threads);
}

}  // namespace rackdet::daemon
