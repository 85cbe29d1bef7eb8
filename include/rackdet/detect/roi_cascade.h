// The 2nd classifier (paper II.B.2, eq. 6) on one merged ROI: the cascade on the 25x21
// window aligned with the ROI's heading, tried at the ROI's candidates best first and then
// around the best pose, with the slack the leg evidence checks make up for.
#pragma once

#include "rackdet/core/types.h"
#include "rackdet/detect/detector_config.h"
#include "rackdet/detect/haar_cascade.h"
#include "rackdet/detect/hypothesis.h"
#include "rackdet/detect/roi_merge.h"

namespace rackdet {

/// The cascade's verdict on `roi` (of the cascade's rack type) in the scan's points,
/// binned by BinByX (every window is cut from the strips of points near its pose).
///
/// A ROI stands for every candidate merged into it: when the window at its best pose is
/// rejected (the matcher's best heading can be a few degrees off when legs of a
/// neighbouring rack or clutter add hits), the next members of the ROI are tried, best
/// first, up to config.roi_attempts; if all are rejected, the eight poses config.roi_jitter
/// cells around the first tried one (see DetectorConfig). The outcome carries the first
/// accepted pose, or the first tried one. Uses config.cascade_slack, roi_attempts,
/// roi_jitter. Pure; safe from any number of threads.
RoiOutcome ClassifyRoi(const HaarCascade& cascade, const Roi& roi, const PointStrips& strips,
                       const DetectorConfig& config);

}  // namespace rackdet
