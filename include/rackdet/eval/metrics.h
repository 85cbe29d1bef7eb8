// Evaluation against ground truth: detection matching, recall / precision / F1, false
// detections per 1000 scans, pose RMSE and 95th percentiles by distance band, and the
// classifier metrics of the pandemic-response-robot paper (confusion matrix, PR and ROC
// curves, AUC). Pure computation.
#pragma once

#include <array>
#include <string>
#include <utility>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/eval/oracle_fit.h"  // DistanceToLegs, SelectPointsOnLegs

namespace rackdet {

/// When a detection counts as finding a truth rack.
struct MatchConfig {
  double max_position_error = 0.25;          ///< [m]
  double max_yaw_error = DegToRad(15.0);     ///< [rad], modulo the rack's yaw period
  double recall_max_range = 3.0;             ///< [m] recall counts racks within this range
  int recall_min_legs = 3;                   ///< ... with at least this many legs visible
  double leg_point_distance = 0.03;          ///< [m] a point within this of a leg's surface is on it
  int leg_min_points = 2;                    ///< a leg with this many points is visible
};

/// Distance bands of the targets. A rack whose footprint contains the sensor is
/// "under"; others are banded by the distance of the rack origin.
enum class Band { k0to1, k1to2, k2to3, kUnder, kFar };
/// Whether a rack-frame point lies inside the rack's footprint (the bounding box of its
/// legs, open): where "under the rack" begins, for bands and docking phases alike.
bool FootprintContains(const RackModel& rack, const Point2& p_rack);
constexpr int kBandCount = 5;
const char* BandName(Band b);
Band BandOf(const RackModel& rack, const Pose2& T_sensor_rack);

/// Number of legs with at least `min_points` scan points within `max_distance` of them.
int VisibleLegs(const RackModel& rack, const Pose2& T_sensor_rack, const Points2& points_sensor,
                double max_distance, int min_points);

/// Pose error samples, with RMSE and percentiles per component.
struct PoseErrorStats {
  std::vector<double> dx, dy, dyaw;  ///< [m], [m], [rad]
  void Add(double ex, double ey, double eyaw);
  std::size_t count() const { return dx.size(); }
  double RmseX() const;
  double RmseY() const;
  double RmseYaw() const;
  double P95X() const;  ///< 95th percentile of |error|
  double P95Y() const;
  double P95Yaw() const;
};

double Rmse(const std::vector<double>& v);
/// p in [0, 1] of |v|, linear interpolation between order statistics.
double AbsPercentile(std::vector<double> v, double p);

/// A binary decision with its score, for the classifier curves.
struct ScoredLabel {
  double score = 0.0;
  bool positive = false;  ///< ground truth
  bool accepted = false;  ///< the classifier's decision at its operating point
};

struct ConfusionMatrix {
  long tp = 0, fp = 0, tn = 0, fn = 0;
  double Precision() const { return tp + fp ? double(tp) / double(tp + fp) : 0.0; }
  double Recall() const { return tp + fn ? double(tp) / double(tp + fn) : 0.0; }
  double F1() const {
    const double p = Precision(), r = Recall();
    return p + r > 0 ? 2 * p * r / (p + r) : 0.0;
  }
};

ConfusionMatrix Confusion(const std::vector<ScoredLabel>& labels);
/// (recall, precision) points as the threshold sweeps from high to low.
std::vector<std::pair<double, double>> PrCurve(std::vector<ScoredLabel> labels);
/// (false positive rate, true positive rate) points from (0,0) to (1,1).
std::vector<std::pair<double, double>> RocCurve(std::vector<ScoredLabel> labels);
/// Area under a curve of (x, y) points sorted by x (trapezoids).
double AreaUnder(const std::vector<std::pair<double, double>>& curve);

/// The outcome of matching one scan's detections with its truth.
struct ScanMatch {
  struct Pair {
    int truth = -1, detection = -1;
    double ex = 0, ey = 0, eyaw = 0;  ///< detection minus truth, sensor frame
  };
  std::vector<Pair> matched;
  std::vector<int> missed_truth;     ///< truth racks that count for recall and were missed
  std::vector<int> ignored_truth;    ///< truth racks outside the recall criteria, not matched
  std::vector<int> false_detections; ///< detections that match no truth rack
};

/// Greedy one-to-one matching by position error, same rack type, within MatchConfig.
/// `counts_for_recall[i]` says whether truth i must be found (range, legs visible).
ScanMatch MatchScan(const std::vector<TruthRack>& truth, const std::vector<bool>& counts_for_recall,
                    const std::vector<Detection>& detections, const std::vector<RackModel>& racks,
                    const MatchConfig& config);

const RackModel* FindRack(const std::vector<RackModel>& racks, const std::string& name);

}  // namespace rackdet
