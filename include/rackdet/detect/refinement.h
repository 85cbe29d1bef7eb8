// Pose refinement of an accepted ROI: multi-reference ICP (eqs. 7-9) or the single-ICP
// baseline, its acceptance tests, then (the proposed method only) the leg fit (leg_fit.h);
// and the verdict of the leg evidence checks (leg_checks.h) on the refined pose.
#pragma once

#include "rackdet/core/types.h"
#include "rackdet/detect/detector_config.h"
#include "rackdet/detect/hypothesis.h"
#include "rackdet/detect/icp.h"
#include "rackdet/detect/leg_checks.h"
#include "rackdet/detect/leg_fit.h"

namespace rackdet {

/// The detection of `rack` at the ROI's pose refined by `icp` (nullptr: not refined, the
/// F-Haar and Traditional Haar baselines) on `points_sensor`, and, in *verdict, kDetected
/// or the first ICP test it fails (min_inliers, max_fit_error + max_fit_error_per_m *
/// range, max_icp_shift). With config.method kProposed and the leg fit enabled, a
/// detection passing the tests gets the leg fit's pose. Pure; safe from any number of
/// threads.
Detection RefinePose(const RackModel& rack, const MultiReferenceIcp* icp, const RoiOutcome& roi,
                     const Points2& points_sensor, const DetectorConfig& config,
                     RoiVerdict* verdict);
/// The same into *detection (its strings keep their buffers), the leg fit in `scratch`; with
/// `runner_up`, the ICP's best converged fit of another view too (MultiReferenceIcp::Refine).
void RefinePose(const RackModel& rack, const MultiReferenceIcp* icp, const RoiOutcome& roi,
                const Points2& points_sensor, const DetectorConfig& config, RoiVerdict* verdict,
                Detection* detection, LegFitScratch* scratch, IcpResult* runner_up = nullptr);
/// RefinePose's steps after the ICP, from its fit `fit` (of `icp`): *detection is set anew
/// (its range fit and beam fields aside).
void RefineFromFit(const RackModel& rack, const MultiReferenceIcp& icp, const IcpResult& fit,
                   const RoiOutcome& roi, const Points2& points_sensor,
                   const DetectorConfig& config, RoiVerdict* verdict, Detection* detection,
                   LegFitScratch* scratch);

/// The verdict of the leg evidence: kDetected, or the first check it fails. Every leg in
/// view that nothing closer hides must show, standing free: legs flush with a wall, on a
/// wider object or without a return do not count.
RoiVerdict LegVerdict(const LegEvidence& ev, const LegCheckConfig& config);

}  // namespace rackdet
