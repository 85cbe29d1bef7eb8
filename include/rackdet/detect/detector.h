// The whole pipeline of the paper's Fig. 1 for one scan: raster (eq. 4), 1st classifier
// (rotation template matching, eq. 5), ROI merge, 2nd classifier (Haar cascade, eq. 6),
// multi-reference ICP (eqs. 7-9), then (ours, the proposed method only) the ICP pose fitted
// to the rack model's leg surfaces (leg_fit.h), then the leg evidence checks.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/haar_cascade.h"
#include "rackdet/detect/icp.h"
#include "rackdet/detect/leg_fit.h"
#include "rackdet/detect/raster.h"
#include "rackdet/detect/reference_view.h"
#include "rackdet/detect/roi_merge.h"
#include "rackdet/detect/template_matcher.h"

namespace rackdet {

class ThreadPool;

/// The four methods of the paper's Table I. kProposed is the product; the others are the
/// baselines that `rackdet bench` measures beside it on the same scans.
enum class DetectionMethod {
  kTraditionalHaar,  ///< the cascade slid over the whole raster at every heading
  kFHaar,            ///< the cascade only in the 1st classifier's merged ROIs
  kFHaarSingleIcp,   ///< F-Haar + ICP against one reference (the rack's whole outline)
  kProposed,         ///< F-Haar + multi-reference ICP, eqs. (7)-(9), + the leg fit
};
const char* MethodName(DetectionMethod m);
/// Parses "haar", "f-haar", "f-haar-icp", "proposed"; false if unknown.
bool ParseMethod(const std::string& name, DetectionMethod* m);

/// Where a ROI's path through the pipeline ended: for `rackdet eval`'s account of missed
/// racks and for pictures. In pipeline order; kDetected is the only success.
enum class RoiVerdict {
  kCascade,        ///< rejected by the cascade
  kIcpDiverged,    ///< ICP did not converge
  kFewInliers,     ///< fewer inlier pairs than min_inliers
  kFitError,       ///< the fit's RMS error above the limit for its range
  kIcpShift,       ///< ICP moved the ROI further than max_icp_shift
  kLegAbsent,      ///< a beam passes through where a leg should stand
  kFewLegs,        ///< fewer free-standing legs than min_present
  kUnexplained,    ///< a leg in view neither stands free nor is hidden by something closer
  kInterior,       ///< returns inside the footprint of a rack that must be empty
  kDuplicate,      ///< a better detection of the same rack was kept
  kExplainedAway,  ///< shares a leg with a better explained detection
  kDetected,
};
const char* VerdictName(RoiVerdict v);

/// What one ROI went through: for the cascade's PR and ROC curves and for pictures.
struct RoiOutcome {
  int rack_index = 0;
  Pose2 T_sensor_rack;        ///< the ROI's coarse pose
  double match_score = 0.0;   ///< eq. (5)
  double cascade_score = 0.0; ///< HaarCascade's score (accepted iff >= accept_score)
  bool accepted = false;      ///< passed the cascade
  RoiVerdict verdict = RoiVerdict::kCascade;
  Pose2 T_refined;            ///< after ICP and the leg fit (the coarse pose if ICP did not run)
  double fit_error = 0.0;     ///< [m] ICP's RMS error, if it ran
};

/// What one Detect() call found, with the cost of each stage.
struct DetectionResult {
  std::vector<Detection> detections;  ///< best first
  std::vector<RoiOutcome> rois;       ///< every ROI the cascade judged
  int candidates = 0;  ///< 1st classifier candidates (all rack types)
  int accepted = 0;    ///< ROIs that passed the cascade
  /// [ms] wall-clock time of each stage on the calling thread (the matcher's includes its
  /// wait for the pool).
  double raster_ms = 0, match_ms = 0, merge_ms = 0, cascade_ms = 0, icp_ms = 0;
};

/// The last check of a detection: do the beams agree that its legs are there?
struct LegCheckConfig {
  double core_fraction = 0.7;     ///< [-] of a leg's half width whose beams are examined
  double support_distance = 0.06; ///< [m] a return this close to the leg's near face supports it
  double through_margin = 0.10;   ///< [m] a return this far beyond the leg went through it
  int min_present = 2;            ///< legs with support a detection needs
  /// Legs in view (in the field of view and range, not hidden by another leg of the rack)
  /// that neither stand free where the rack puts them nor are hidden by something closer
  /// (flush with a surface, on an object wider than a leg, or with no return at all) that a
  /// detection may have. A rack seen whole shows every leg: 0 took the last false
  /// detections off the real recordings (a table whose fourth leg is a wall) and cost no
  /// recall on data/scans.
  int max_unexplained = 0;
  /// [m] clearance from the legs' faces and the panels within which a return does not count
  /// as inside the footprint (mixed pixels, noise).
  double interior_margin = 0.05;
  /// A rack the robot docks under is empty at the LiDAR's height: more returns than this
  /// inside its footprint (clear of legs and panels) refute it. < 0: not checked.
  /// data/scans' true detections show at most 3 (mixed pixels and stray returns).
  int max_interior = 4;
  /// [m] a leg is a post standing free: beyond its edges, on at least one side, the beams
  /// return farther than its near face by this much (or not at all). A "leg" whose
  /// surroundings continue at its depth on both sides is a wall or a panel, not a leg.
  double silhouette_margin = 0.03;
  double silhouette_span = 0.12;  ///< [m] examined on each side of a leg, beyond its edge
  /// [m] a leg's returns may span its widest silhouette plus two beam spacings plus this;
  /// a wider object there is not the leg (a table's panel, a box). < 0: not checked.
  double max_width_excess = 0.03;
  double width_step = 0.03;  ///< [m] range change between neighbouring beams that ends an object
};

/// Per leg of a rack at T_sensor_rack: supported by a return and standing free (present),
/// supported but flush with a surface around it (flush), passed through by beams that
/// return from beyond it or not at all (absent), or neither (hidden by another leg or
/// something closer, outside the field of view or range: unknown).
struct LegEvidence {
  int present = 0, absent = 0, unknown = 0;
  int occluded = 0;  ///< of the unknown: hidden by something closer than the leg
  int in_view = 0;   ///< legs in the field of view and range, not hidden by another leg
  int interior = 0;  ///< valid returns inside the footprint, clear of legs and panels
  int flush = 0;     ///< legs with support but no silhouette: part of a larger surface
  int wide = 0;      ///< legs with support on an object wider than the leg
};
LegEvidence CheckLegs(const Scan& scan, const RackModel& rack, const Pose2& T_sensor_rack,
                      const LegCheckConfig& config = {});

/// Valid returns of `scan` inside the footprint of a rack at T_sensor_rack: the box of its
/// legs' centres, shrunk by the largest leg's half size and `margin` [m], less returns within
/// `margin` of a panel.
int CountInteriorReturns(const Scan& scan, const RackModel& rack, const Pose2& T_sensor_rack, double margin);

/// Every stage's parameters, defaults in the structs; parsed and validated in one place
/// (config.h) at start-up.
struct DetectorConfig {
  RasterConfig raster;
  TemplateMatcherConfig matcher;
  RoiMergeConfig merge;
  IcpConfig icp;
  DetectionMethod method = DetectionMethod::kProposed;
  /// [stages] a ROI may fail this many of the cascade's last stages (of 12). The leg
  /// evidence checks after ICP reject what the last stages would have: measured on
  /// data/scans, 3 raises recall within 3 m from 97.9 % (0) to 98.7 % at 99.7 % precision.
  double cascade_slack = 3.0;
  int roi_attempts = 6;             ///< candidates of a ROI tried by the cascade, best first
  /// [raster cells] a ROI whose candidates the cascade all rejects is tried at its best pose
  /// moved by this in x and y (8 poses, first accepted wins); 0: not tried. The matcher's
  /// grid puts poses up to a cell off, the cascade was trained within half a cell: measured
  /// on data/scans, 0.5 raises recall within 3 m from 98.70 % to 99.41 %.
  double roi_jitter = 0.5;
  int min_inliers = 5;              ///< an ICP fit with fewer inlier pairs is rejected
  /// An ICP fit whose RMS error exceeds max_fit_error + max_fit_error_per_m * range is
  /// rejected: a rack's fit is as good as the sensor's noise at that range allows, a
  /// look-alike's (a table, chair legs) is worse. Defaults suit a sensor of about 10 mm +
  /// 0.2 % of range; widen them for a noisier one.
  double max_fit_error = 0.011;        ///< [m]
  double max_fit_error_per_m = 0.002;  ///< [m/m]
  double max_icp_shift = 0.20;      ///< [m] ICP moving a ROI further than this is rejected
  double duplicate_radius = 0.30;   ///< [m] detections closer than this are one rack
  /// [m] legs of two detections closer than their half sizes plus this are one leg: two
  /// racks cannot share it, the one with fewer free-standing legs is dropped.
  double leg_clearance = 0.0;
  /// [-] legs of two detections whose centres are closer than this fraction of their half
  /// sizes summed stand in one place: of such detections only the subset explaining the
  /// most free-standing legs is kept (the others are phantoms borrowing the legs). Touching
  /// legs (distance = the sum) are not. The phantoms of data/scans mostly lie below 0.1, a
  /// few up to 0.53 (ICP fits a borrowed leg a little off); two racks whose legs stand 1 cm
  /// apart come as close as 0.6 (DetectorTest.TwoRacksTouchingAreTwoDetections: each fit is
  /// pulled towards the other rack's leg), so the margin is kept on their side.
  double coincident_leg = 0.5;
  /// The last stage of the proposed method: the ICP pose fitted to the rack model's leg
  /// surfaces (leg_fit.h). The baselines (single ICP) do not have it.
  LegFitConfig leg_fit;
  bool check_legs = true;           ///< the leg evidence check (Detect() only: needs the beams)
  LegCheckConfig legs;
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
  /// The same on points already in the sensor frame, without the beams: the leg evidence
  /// check (which needs them) is skipped.
  DetectionResult DetectPoints(const Points2& points_sensor, ThreadPool& pool,
                               const SearchHint& hint = {}) const;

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
  DetectionResult Run(const Points2& points_sensor, const Scan* scan, ThreadPool& pool,
                      const SearchHint& hint) const;
  bool Wanted(int rack_index, const SearchHint& hint) const;
  std::vector<Candidate> SlideCascade(int rack_index, const Points2& points) const;
  Detection Refine(const Rack& rack, const RoiOutcome& roi, const Points2& points, RoiVerdict* verdict) const;

  DetectorConfig config_;
  std::vector<Rack> racks_;
  std::vector<RackModel> models_;
};

/// Yaw of a rack with n-fold symmetry expressed in (-period/2, period/2], or, given a prior,
/// the equivalent yaw closest to it.
double CanonicalYaw(double yaw, double period, const std::optional<double>& prior = std::nullopt);

}  // namespace rackdet
