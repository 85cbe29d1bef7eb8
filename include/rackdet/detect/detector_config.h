// The detector's parameters: the method of the paper's Table I and every stage's config,
// defaults in the structs; parsed and validated in one place (config.h) at start-up.
#pragma once

#include <string>

#include "rackdet/detect/beam_verifier.h"
#include "rackdet/detect/icp.h"
#include "rackdet/detect/leg_checks.h"
#include "rackdet/detect/leg_fit.h"
#include "rackdet/detect/range_fit.h"
#include "rackdet/detect/raster.h"
#include "rackdet/detect/roi_merge.h"
#include "rackdet/detect/template_matcher.h"

namespace rackdet {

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
  /// After the leg fit (the proposed method, Detect() only: needs the ranges): the pose of
  /// maximum likelihood of the ranges the beams measured (range_fit.h), and its covariance.
  RangeFitConfig range_fit;
  /// Then (the proposed method, Detect() only) the beams' evidence for the rack at its pose,
  /// from the sensor's physics (beam_verifier.h), under range_fit's noise model.
  BeamVerifierConfig verifier;
  bool check_legs = true;           ///< the leg evidence check (Detect() only: needs the beams)
  LegCheckConfig legs;
};

}  // namespace rackdet
