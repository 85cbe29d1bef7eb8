#include "rackdet/detect/roi_cascade.h"

#include <array>
#include <cmath>

namespace rackdet {
namespace {

// The matcher's poses lie on its grid (a raster cell, a heading step), the cascade was
// trained on windows within half a cell of the truth: a ROI rejected at its best pose is
// tried at the eight poses roi_jitter cells around it, in the rack's frame. The eight share
// the base pose's heading: the points near it are moved into its window's cells once, and
// each shifted window is cut from those.
void TryJitteredPoses(const HaarCascade& cascade, const PointStrips& strips, double accept_score,
                      double jitter, RoiOutcome& o) {
  constexpr int kCapacity = 512;  // points near a window; more (a dense scan): cut each directly
  std::array<Point2, kCapacity> uv;
  const Pose2 base = o.T_sensor_rack;
  const double step = jitter * cascade.resolution();
  const int count =
      WindowCoordinates(strips, base, cascade.resolution(), std::abs(jitter), uv.data(), kCapacity);
  const double c = std::cos(base.yaw), s = std::sin(base.yaw);
  for (int a = -1; a <= 1 && !o.accepted; ++a) {
    for (int b = -1; b <= 1 && !o.accepted; ++b) {
      if (a == 0 && b == 0) continue;
      const Pose2 p(base.x + step * (c * a - s * b), base.y + step * (s * a + c * b), base.yaw);
      const CascadeResult cr =
          cascade.Evaluate(count >= 0 ? CutShifted(uv.data(), count, a * jitter, b * jitter)
                                      : ExtractWindow(strips, p, cascade.resolution()));
      if (cr.score >= accept_score) {
        o.T_sensor_rack = p;
        o.cascade_score = cr.score;
        o.accepted = true;
      }
    }
  }
}

}  // namespace

RoiOutcome ClassifyRoi(const HaarCascade& cascade, const Roi& roi, const PointStrips& strips,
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
        cascade.Evaluate(ExtractWindow(strips, c.T_sensor_rack,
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
    TryJitteredPoses(cascade, strips, accept_score, config.roi_jitter, o);
  }
  if (first) {  // no member tried (roi_attempts <= 0): the ROI's own pose
    const CascadeResult cr =
        cascade.Evaluate(ExtractWindow(strips, roi.best.T_sensor_rack,
                                                cascade.resolution()));
    o.cascade_score = cr.score;
    o.accepted = cr.score >= accept_score;
  }
  return o;
}

}  // namespace rackdet
