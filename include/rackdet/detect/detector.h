// The whole pipeline of the paper's Fig. 1 for one scan: raster (eq. 4), 1st classifier
// (rotation template matching, eq. 5), ROI merge, 2nd classifier (Haar cascade, eq. 6),
// multi-reference ICP (eqs. 7-9), then (ours, the proposed method only) the ICP pose fitted
// to the rack model's leg surfaces (leg_fit.h), then the leg evidence checks and the
// arbitration between the hypotheses. Each stage is its own unit; the Detector owns the
// trained pieces and wires the stages together.
#pragma once

#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/arbitration.h"
#include "rackdet/detect/detector_config.h"
#include "rackdet/detect/haar_cascade.h"
#include "rackdet/detect/hypothesis.h"
#include "rackdet/detect/icp.h"
#include "rackdet/detect/leg_checks.h"
#include "rackdet/detect/leg_fit.h"
#include "rackdet/detect/range_fit.h"
#include "rackdet/detect/reference_view.h"
#include "rackdet/detect/template_matcher.h"

namespace rackdet {

class ThreadPool;

/// What one Detect() call found, with the cost of each stage.
struct DetectionResult {
  std::vector<Detection> detections;  ///< best first
  std::vector<RoiOutcome> rois;       ///< every ROI the cascade judged
  int candidates = 0;  ///< 1st classifier candidates (all rack types)
  int accepted = 0;    ///< ROIs that passed the cascade
  /// The caps that bound a scan's cost ('Embedded speed', worst case), where they bit: rack
  /// types whose matcher returned its max_candidates (the cap then decided which local maxima
  /// were kept; the search pruned below the worst kept one), and the ROIs the merge would have
  /// formed beyond max_rois (left out). The cascade and the ICP run per ROI, so these two bound
  /// every later stage.
  int candidate_caps = 0;
  int rois_left_out = 0;
  /// [ms] wall-clock time of each stage on the calling thread (the matcher's includes its
  /// wait for the pool).
  double raster_ms = 0, match_ms = 0, merge_ms = 0, cascade_ms = 0, icp_ms = 0;
};

/// One rack type's trained pieces: the model, its cascade and its reference views.
struct RackPipeline {
  RackModel model;
  HaarCascade cascade;
  std::vector<ReferenceView> references;  ///< viewpoint views plus the "outline" one
};

/// The whole detector for a set of rack types.
///
/// Contract: built once at start-up (template banks, k-d trees); Detect() is const and may
/// be called from several threads at once with different pools. Results do not depend on
/// the pool's size: the matcher writes one slot per heading and every later stage one slot
/// per ROI, and all orderings break ties by index.
class Detector {
 public:
  Detector(std::vector<RackPipeline> racks, const DetectorConfig& config);

  DetectionResult Detect(const Scan& scan, ThreadPool& pool, const SearchHint& hint = {}) const;
  /// The same into *result, whose vectors keep their capacity. The working memory comes
  /// from buffers the detector owns (one set per concurrent caller, reused scan after
  /// scan): once they and *result have grown, this allocates nothing (the proposed method
  /// and the F-Haar baselines; the sliding Traditional Haar baseline still allocates).
  void Detect(const Scan& scan, ThreadPool& pool, const SearchHint& hint,
              DetectionResult* result) const;
  /// The same on points already in the sensor frame, without the beams: the leg evidence
  /// check (which needs them) is skipped.
  DetectionResult DetectPoints(const Points2& points_sensor, ThreadPool& pool,
                               const SearchHint& hint = {}) const;
  void DetectPoints(const Points2& points_sensor, ThreadPool& pool, const SearchHint& hint,
                    DetectionResult* result) const;

  std::vector<std::string> rack_names() const;
  const std::vector<RackModel>& models() const { return models_; }
  const DetectorConfig& config() const { return config_; }

 private:
  struct Rack {
    RackPipeline pipeline;
    TemplateMatcher matcher;
    MultiReferenceIcp multi_icp;   // the viewpoint references
    MultiReferenceIcp single_icp;  // the outline reference alone
  };
  struct Scratch;  // one Detect call's working memory (detector.cc)
  // Free Scratch sets, one per concurrent caller. Copies and moves start empty.
  class ScratchPool {
   public:
    ScratchPool();
    ScratchPool(const ScratchPool&);
    ScratchPool& operator=(const ScratchPool&);
    ~ScratchPool();
    std::unique_ptr<Scratch> Take();
    void Give(std::unique_ptr<Scratch> scratch);

   private:
    std::mutex mutex_;
    std::vector<std::unique_ptr<Scratch>> free_;
  };
  class Lease;
  struct Stage;  // what the per-ROI tasks of one Run share (detector.cc)

  // The pipeline; `scan` and `beams` (ScanToBeamPoints(*scan), whose points are
  // points_sensor) are null without beams.
  void Run(const Points2& points_sensor, const Scan* scan, const ScanPoints* beams,
           ThreadPool& pool, const SearchHint& hint, Scratch& scratch,
           DetectionResult* result) const;
  bool Wanted(int rack_index, const SearchHint& hint) const;
  // The 1st classifier's candidates of every wanted rack type (the sliding cascade's for
  // the Traditional Haar baseline) into scratch.candidates, timed into *result.
  void FindCandidates(const Points2& points_sensor, ThreadPool& pool, const SearchHint& hint,
                      Scratch& scratch, DetectionResult* result) const;
  const MultiReferenceIcp* IcpOf(const Rack& rack) const;  // nullptr: the method has none
  std::size_t CandidateBound() const;  // the matchers' candidates of one scan, at most
  // Grows the per-ROI buffers (and the ICP's, for pool_size tasks at once) to their bounds
  // for scans of `points` points.
  void PrepareSlots(std::size_t points, int pool_size, Scratch& scratch) const;
  // The working memory of one ROI slot's refinement and checks.
  struct SlotScratch {
    LegFitScratch leg_fit;
    RangeFitScratch range_fit;
    LegCheckScratch leg_check;
    IcpResult runner_up;    // the ICP's best converged fit of another view
    Detection alternative;  // refined from it when the beams refute the winner's pose
  };
  // Refinement (ICP, leg fit, range fit) and leg checks of one hypothesis the cascade judged.
  void Verify(const Points2& points_sensor, const Scan* scan, const ScanPoints* beams,
              Hypothesis& h, SlotScratch& slot) const;
  // The range fit and the beams' evidence of a refined pose (the proposed method); true when
  // the beams were weighed.
  bool FitAndWeigh(const RackModel& model, const Scan& scan, RoiVerdict* verdict,
                   Detection* refined, SlotScratch& slot) const;

  DetectorConfig config_;
  std::vector<Rack> racks_;
  std::vector<RackModel> models_;
  std::vector<double> yaw_periods_;  ///< [rad] models_[i].YawPeriod()
  std::size_t max_legs_ = 0;         ///< of any rack type
  std::size_t max_panels_ = 0;       ///< of any rack type
  mutable ScratchPool scratch_;
};

}  // namespace rackdet
