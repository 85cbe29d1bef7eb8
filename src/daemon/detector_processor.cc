#include "daemon/detector_processor.h"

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
  std::vector<std::string> rack_names() const override { return detector_->rack_names(); }

 private:
  std::unique_ptr<Detector> detector_;
  ThreadPool pool_;
};

}  // namespace

std::unique_ptr<ScanProcessor> MakeDetectorProcessor(const DaemonConfig& config) {
  // Every [detector] parameter, validated when the file was read.
  auto detector =
      LoadDetector(config.detector.models_dir, config.detector.racks, config.detector.config);
  return std::make_unique<DetectorProcessor>(std::move(detector), config.detector.threads);
}

}  // namespace rackdet::daemon
