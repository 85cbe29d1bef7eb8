// Accumulates a detector's results against the logs' truth, scene by scene and band by
// band, with the oracle floor beside every pose error. Shared by `eval` and `bench`.
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include "rackdet/detector.h"
#include "rackdet/metrics.h"
#include "rackdet/scan_log.h"

namespace rackdet::cli {

struct BandStats {
  long counted = 0;  ///< truth racks that count for recall
  long found = 0;    ///< ... that were matched
  PoseErrorStats errors;  ///< every matched truth rack, counted or not
  PoseErrorStats oracle;  ///< the oracle floor on the same racks
};

struct SceneStats {
  long scans = 0;
  long detections = 0;
  long false_detections = 0;
  long truth = 0;
  std::array<BandStats, kBandCount> bands;

  double Recall() const;
  double Precision() const;
  double FalsePer1000() const { return scans ? 1000.0 * double(false_detections) / double(scans) : 0.0; }
  long found() const;
  long counted() const;
  long matched() const;
};

class Evaluation {
 public:
  Evaluation(std::vector<RackModel> models, const MatchConfig& match, bool oracle);

  void Add(const std::string& scene, const LogRecord& record, const Points2& points_sensor,
           const DetectionResult& result);

  const std::map<std::string, SceneStats>& scenes() const { return scenes_; }
  SceneStats Total() const;
  /// One label per ROI the cascade judged: positive if it lies on a truth rack of its type.
  const std::vector<ScoredLabel>& roi_labels() const { return roi_labels_; }
  const std::vector<RackModel>& models() const { return models_; }

 private:
  std::vector<RackModel> models_;
  MatchConfig match_;
  bool oracle_;
  std::map<std::string, SceneStats> scenes_;
  std::vector<ScoredLabel> roi_labels_;
};

/// Scene name of a log: its file name without directories and recording extensions.
std::string SceneName(const std::string& path);

}  // namespace rackdet::cli
