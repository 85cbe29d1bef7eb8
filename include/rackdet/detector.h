// The whole pipeline of the paper's Fig. 1 for one scan: raster (eq. 4), 1st classifier
// (rotation template matching, eq. 5), ROI merge, 2nd classifier (Haar cascade, eq. 6),
// multi-reference ICP (eqs. 7-9).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rackdet/types.h"

namespace rackdet {

class ThreadPool;

/// Optional prior for one scan: restrict the search to one rack type and/or a window
/// around a prior pose (the daemon's `set_target`).
struct SearchHint {
  std::string rack;                 ///< empty: every rack type
  std::optional<Pose2> T_sensor_rack;  ///< prior pose
  double radius = 0.5;              ///< [m] search window half-size around the prior
  double yaw_window = 0.35;         ///< [rad] heading window half-size around the prior
};

/// What one Detect() call found, with the cost of each stage.
struct DetectionResult {
  std::vector<Detection> detections;  ///< best first
  int candidates = 0;  ///< 1st classifier candidates (all rack types)
  int rois = 0;        ///< after the ROI merge
  int accepted = 0;    ///< passed the cascade
  double raster_ms = 0, match_ms = 0, merge_ms = 0, cascade_ms = 0, icp_ms = 0;  ///< [ms] thread CPU
};

// The Detector class (declared below by the lead once the stages land):
//   class Detector {
//    public:
//     DetectionResult Detect(const Scan& scan, ThreadPool& pool, const SearchHint& hint = {}) const;
//     std::vector<std::string> rack_names() const;
//   };
// and in the io library (include/rackdet/detector_io.h):
//   std::unique_ptr<Detector> LoadDetector(const std::string& models_dir,
//                                          const std::vector<std::string>& racks /*empty: all*/,
//                                          const DetectorConfig& config);

}  // namespace rackdet
