// Accumulates a detector's results against the logs' truth, scene by scene and band by
// band, with the Cramér-Rao bound (the accuracy target) and the oracle beside every pose
// error. Shared by `eval` and `bench`.
#pragma once

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "rackdet/detect/detector.h"
#include "rackdet/eval/crb.h"
#include "rackdet/eval/metrics.h"
#include "rackdet/formats/scan_log.h"

namespace rackdet::cli {

/// The Cramér-Rao bound (rackdet/eval/crb.h) over the matched racks that have one, with the
/// detector's errors on the same racks: the band's bound is sqrt(mean of the racks'
/// variances), so that RMSE / CRB compares a mean squared error with its bound.
struct CrbStats {
  long racks = 0;      ///< matched racks with a bound
  long unbounded = 0;  ///< matched racks without one (too few beams that count)
  double var_x = 0.0, var_y = 0.0, var_yaw = 0.0;  ///< [m^2], [m^2], [rad^2] summed over racks
  PoseErrorStats errors;                           ///< the detector's errors on these racks

  void Add(const RackCrb& crb, double ex, double ey, double eyaw);
  void Merge(const CrbStats& other);
  double CrbX() const;    ///< [m]; NaN without racks
  double CrbY() const;    ///< [m]
  double CrbYaw() const;  ///< [rad]
};

struct BandStats {
  long counted = 0;  ///< truth racks that count for recall
  long found = 0;    ///< ... that were matched
  PoseErrorStats errors;  ///< every matched truth rack, counted or not
  PoseErrorStats oracle;  ///< the oracle (least squares on the points on the legs), same racks
  CrbStats crb;           ///< the bound, on the matched racks that have one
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

/// A failure of the detector on one scan: a truth rack that counted for recall and was not
/// found ("missed"), with the stage that lost it (the furthest any ROI near it, within the
/// match tolerance, got; "no-roi" if the 1st classifier proposed none there, "pose-off" if
/// one was detected but too far from it), or a detection that matches no truth rack
/// ("false", with the nearest truth rack of any type as `rack` and `T_sensor_rack`).
struct Failure {
  bool false_detection = false;
  std::string scene;
  long scan = 0;             ///< index of the scan in its file, from 0
  double stamp = 0.0;
  std::string rack;          ///< the truth rack (false: the nearest one, empty if none)
  Pose2 T_sensor_rack;       ///< its truth pose
  std::string stage;         ///< missed: the stage that lost it
  Pose2 detected_pose;       ///< false: the detection
  std::string detected_rack; ///< false: its rack type
  bool has_roi = false;      ///< a ROI near it: the next fields are that ROI's
  Pose2 roi_pose;            ///< coarse pose
  Pose2 refined_pose;        ///< after ICP
  double cascade_score = 0.0;
  double fit_error = 0.0;    ///< [m]
};

class Evaluation {
 public:
  Evaluation(std::vector<RackModel> models, const MatchConfig& match, bool oracle);

  /// One scan. With `noise`, the Cramér-Rao bound of every truth rack (the others occlude
  /// it) from this scan's beams, under that range noise.
  void Add(const std::string& scene, const LogRecord& record, const Points2& points_sensor,
           const DetectionResult& result, const RangeNoise* noise = nullptr);

  const std::map<std::string, SceneStats>& scenes() const { return scenes_; }
  SceneStats Total() const;
  /// One label per ROI the cascade judged: positive if it lies on a truth rack of its type.
  const std::vector<ScoredLabel>& roi_labels() const { return roi_labels_; }
  /// One label per hypothesis the beam verifier judged (score: its log-likelihood ratio):
  /// positive if its refined pose lies on a truth rack of its type.
  const std::vector<ScoredLabel>& verifier_labels() const { return verifier_labels_; }
  const std::vector<RackModel>& models() const { return models_; }
  const std::vector<Failure>& failures() const { return failures_; }
  /// Per rack type, the matched racks' mean error along the line of sight (sensor to the
  /// rack's origin, + away from the sensor) and their number: a bias the RMSE does not show.
  struct LineOfSight {
    double sum = 0.0;  ///< [m]
    long racks = 0;
    double Mean() const { return racks ? sum / double(racks) : 0.0; }
  };
  const std::map<std::string, LineOfSight>& line_of_sight() const { return line_of_sight_; }
  /// Where the cost caps bit (DetectionResult::candidate_caps, rois_left_out), over the scans.
  struct Caps {
    long scans = 0;              ///< scans evaluated
    long candidate_scans = 0;    ///< scans in which a matcher returned its max_candidates
    long roi_scans = 0;          ///< scans in which max_rois left a ROI out
    long rois_left_out = 0;      ///< ROIs left out, summed
  };
  const Caps& caps() const { return caps_; }

 private:
  std::vector<RackModel> models_;
  MatchConfig match_;
  bool oracle_;
  std::map<std::string, SceneStats> scenes_;
  std::vector<ScoredLabel> roi_labels_;
  std::vector<ScoredLabel> verifier_labels_;
  std::vector<Failure> failures_;
  std::map<std::string, LineOfSight> line_of_sight_;
  Caps caps_;
};

/// The range noise the simulator wrote in a log's header comment ("... noise sigma 0.01 m +
/// 0.002 * range, ..."; simulate_command.cc), or nullopt for any other comment.
std::optional<RangeNoise> SimulatorNoise(const std::string& comment);

/// `v` printed with the printf format `fmt` (one double), "-" when it is not finite: the
/// cells of eval's tables.
std::string Fmt(const char* fmt, double v);

/// Scene name of a log: its file name without directories and recording extensions.
std::string SceneName(const std::string& path);

}  // namespace rackdet::cli
