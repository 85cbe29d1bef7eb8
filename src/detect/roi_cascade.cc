#include "rackdet/detect/roi_cascade.h"

#include <cmath>

namespace rackdet {
namespace {

// The matcher's poses lie on its grid (a raster cell, a heading step), the cascade was
// trained on windows within half a cell of the truth: a ROI rejected at its best pose is
// tried at the eight poses roi_jitter cells around it, in the rack's frame.
void TryJitteredPoses(const HaarCascade& cascade, const Points2& points_by_x, double accept_score,
                      double jitter, RoiOutcome& o) {
  const Pose2 base = o.T_sensor_rack;
  const double step = jitter * cascade.resolution();
  const double c = std::cos(base.yaw), s = std::sin(base.yaw);
  for (int a = -1; a <= 1 && !o.accepted; ++a) {
    for (int b = -1; b <= 1 && !o.accepted; ++b) {
      if (a == 0 && b == 0) continue;
      const Pose2 p(base.x + step * (c * a - s * b), base.y + step * (s * a + c * b), base.yaw);
      const CascadeResult cr =
          cascade.Evaluate(ExtractWindowSortedByX(points_by_x, p, cascade.resolution()));
      if (cr.score >= accept_score) {
        o.T_sensor_rack = p;
        o.cascade_score = cr.score;
        o.accepted = true;
      }
    }
  }
}

}  // namespace

RoiOutcome ClassifyRoi(const HaarCascade& cascade, const Roi& roi, const Points2& points_by_x,
                       const DetectorConfig& config) {
  RoiOutcome o;
  o.rack_index = roi.best.rack_index;
  o.T_sensor_rack = roi.best.T_sensor_rack;
  o.match_score = roi.best.score;
  // The cascade's own decision is score >= accept_score(); a slack of k lets a window
  // through that fails only its last k stages (the ICP and leg checks come after).
  const double accept_score = cascade.accept_score() - config.cascade_slack;
  int attempts = 0;
  bool first = true;
  for (const Candidate& c : roi.members) {  // best first
    if (attempts >= config.roi_attempts) break;
    ++attempts;
    const CascadeResult cr =
        cascade.Evaluate(ExtractWindowSortedByX(points_by_x, c.T_sensor_rack,
                                                cascade.resolution()));
    const bool accepted = cr.score >= accept_score;
    if (first || accepted) {
      o.T_sensor_rack = c.T_sensor_rack;
      o.match_score = c.score;
      o.cascade_score = cr.score;
      o.accepted = accepted;
      first = false;
    }
    if (accepted) break;
  }
  if (!first && !o.accepted && config.roi_jitter > 0.0) {
    TryJitteredPoses(cascade, points_by_x, accept_score, config.roi_jitter, o);
  }
  if (first) {  // no member tried (roi_attempts <= 0): the ROI's own pose
    const CascadeResult cr =
        cascade.Evaluate(ExtractWindowSortedByX(points_by_x, roi.best.T_sensor_rack,
                                                cascade.resolution()));
    o.cascade_score = cr.score;
    o.accepted = cr.score >= accept_score;
  }
  return o;
}

}  // namespace rackdet
