// What the detector knows of one region of interest on its way through the pipeline: the
// 2nd classifier's outcome, the refined pose, the leg evidence and, for the arbitration,
// where its legs stand. One value per ROI, written by the one task that handles the ROI.
#pragma once

#include <limits>

#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/leg_checks.h"

namespace rackdet {

/// Where a ROI's path through the pipeline ended: for `rackdet eval`'s account of missed
/// racks and for pictures. In pipeline order; kDetected is the only success.
enum class RoiVerdict {
  kCascade,        ///< rejected by the cascade
  kIcpDiverged,    ///< ICP did not converge
  kFewInliers,     ///< fewer inlier pairs than min_inliers
  kFitError,       ///< the fit's RMS error above the limit for its range
  kIcpShift,       ///< ICP moved the ROI further than max_icp_shift
  kBeamEvidence,   ///< the beams' evidence for the rack below min_llr (beam_verifier.h)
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
  /// The beams' log-likelihood ratio for the rack at T_refined (beam_verifier.h); NaN if
  /// the hypothesis did not get that far.
  double beam_llr = std::numeric_limits<double>::quiet_NaN();
};

/// A leg of a hypothesis where its refined pose puts it, in the sensor frame.
struct LegDisc {
  Point2 center = Point2::Zero();  ///< [m]
  double half = 0.0;               ///< [m] half the leg's size
};
using LegDiscs = std::vector<LegDisc, Eigen::aligned_allocator<LegDisc>>;

/// The legs of `rack` at T_sensor_rack.
LegDiscs PlaceLegs(const RackModel& rack, const Pose2& T_sensor_rack);
/// The same into *legs (its buffer reused).
void PlaceLegs(const RackModel& rack, const Pose2& T_sensor_rack, LegDiscs* legs);

/// One ROI's state from the 2nd classifier to the arbitration.
struct Hypothesis {
  RoiOutcome outcome;    ///< reported in DetectionResult::rois; the arbitration sets its verdict
  Detection refined;     ///< the detection after ICP and the leg fit (if accepted)
  LegEvidence evidence;  ///< of the leg checks (zero if they did not run)
  LegDiscs legs;         ///< PlaceLegs at the refined pose (only if ok)
  bool ok = false;       ///< passed every check: a candidate for the arbitration
};

}  // namespace rackdet
