#include "rackdet/detect/refinement.h"

#include <cmath>

#include "rackdet/detect/leg_fit.h"

namespace rackdet {

Detection RefinePose(const RackModel& rack, const MultiReferenceIcp* icp, const RoiOutcome& roi,
                     const Points2& points, const DetectorConfig& config, RoiVerdict* verdict) {
  Detection d;
  LegFitScratch scratch;
  RefinePose(rack, icp, roi, points, config, verdict, &d, &scratch);
  return d;
}

namespace {

// The detection at the ROI's own pose, before any refinement. Field by field, so that the
// strings keep their buffers.
void Unrefined(const RackModel& rack, const RoiOutcome& roi, Detection* out) {
  Detection& d = *out;
  d.rack = rack.name;
  d.T_sensor_rack = roi.T_sensor_rack;
  d.score = roi.cascade_score;
  d.match_score = roi.match_score;
  d.fit_error = 0.0;
  d.reference = -1;
  d.reference_name.clear();
  d.icp_iterations = 0;
  d.inliers = 0;
  d.converged = false;
  d.leg_fit = false;
}

}  // namespace

void RefinePose(const RackModel& rack, const MultiReferenceIcp* icp, const RoiOutcome& roi,
                const Points2& points, const DetectorConfig& config, RoiVerdict* verdict,
                Detection* out, LegFitScratch* scratch, IcpResult* runner_up) {
  if (icp == nullptr) {
    Unrefined(rack, roi, out);
    *verdict = RoiVerdict::kDetected;
    return;
  }
  RefineFromFit(rack, *icp, icp->Refine(points, roi.T_sensor_rack, runner_up), roi, points, config,
                verdict, out, scratch);
}

void RefineFromFit(const RackModel& rack, const MultiReferenceIcp& icp, const IcpResult& r,
                   const RoiOutcome& roi, const Points2& points, const DetectorConfig& config,
                   RoiVerdict* verdict, Detection* out, LegFitScratch* scratch) {
  Detection& d = *out;
  Unrefined(rack, roi, out);
  *verdict = RoiVerdict::kDetected;
  d.T_sensor_rack = r.T_sensor_rack;
  d.fit_error = r.fit_error;
  d.reference = r.reference;
  if (r.reference >= 0)
    d.reference_name = icp.references()[static_cast<std::size_t>(r.reference)].name;
  d.icp_iterations = r.iterations;
  d.inliers = r.inliers;
  d.converged = r.converged;
  const double shift =
      std::hypot(r.T_sensor_rack.x - roi.T_sensor_rack.x, r.T_sensor_rack.y - roi.T_sensor_rack.y);
  const double range = std::hypot(r.T_sensor_rack.x, r.T_sensor_rack.y);
  if (!r.converged)
    *verdict = RoiVerdict::kIcpDiverged;
  else if (r.inliers < config.min_inliers)
    *verdict = RoiVerdict::kFewInliers;
  else if (r.fit_error > config.max_fit_error + config.max_fit_error_per_m * range)
    *verdict = RoiVerdict::kFitError;
  else if (shift > config.max_icp_shift)
    *verdict = RoiVerdict::kIcpShift;
  if (*verdict == RoiVerdict::kDetected && config.method == DetectionMethod::kProposed &&
      config.leg_fit.enabled) {
    const LegFitResult fit = FitLegs(rack, points, d.T_sensor_rack, config.leg_fit, scratch);
    d.T_sensor_rack = fit.T_sensor_rack;
    d.leg_fit = fit.applied;
  }
}

RoiVerdict LegVerdict(const LegEvidence& ev, const LegCheckConfig& config) {
  // Negative evidence: a beam that passes through where a leg should stand refutes the
  // rack, whatever the cascade said; and a rack shows at least two of its legs.
  if (ev.absent > 0) return RoiVerdict::kLegAbsent;
  if (ev.present < config.min_present) return RoiVerdict::kFewLegs;
  if (ev.in_view - ev.present - ev.occluded > config.max_unexplained)
    return RoiVerdict::kUnexplained;
  if (config.max_interior >= 0 && ev.interior > config.max_interior) return RoiVerdict::kInterior;
  return RoiVerdict::kDetected;
}

}  // namespace rackdet
